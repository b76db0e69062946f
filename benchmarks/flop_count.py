"""Floating-point operations of one closed-loop run-step, counted by executing the kernel's source.

``python -m benchmarks.flop_count [steps]`` runs the ``dice-shuttle-1997`` preset (every fan on,
jets once per step, ``accuracy = "fast"``, noise on) through ``closed_loop_kernel`` as plain
Python (``NUMBA_DISABLE_JIT=1``, set before numba is imported), with the kernel modules' source
rewritten on import so that every binary ``+ - * /`` whose operands include a float, every
``math`` function and every normal draw is counted, each against the part of the step it belongs
to. Integer arithmetic (indices, step counters) is not counted; ``min``/``max``/``abs`` and
comparisons are counted apart, as selects rather than flops; a unary minus is a sign flip, not
a flop. The count is of the operations the source asks for: the compiler may fold a few (a
product by 1.0, a repeated cross product) and fuses the jets' Horner steps into FMAs, which is
what docs/performance.md discusses. Not part of ``middeck bench`` (it times nothing).

The cross-check of the hand count in docs/performance.md ("Flops of one run-step and the
distance to peak"). It runs about 25 steps a second (pure Python with a counter), so the
default, the preset's 4200 steps, takes about 3 minutes.
"""

from __future__ import annotations

import ast
import importlib.abc
import importlib.machinery
import math
import os
import sys
from collections import Counter, defaultdict

# modules whose arithmetic is counted (the closed loop's per-step code)
COUNTED = {
    "middeck.engine.closed_loop",
    "middeck.engine.flyer",
    "middeck.engine.vec",
    "middeck.core.airjets",
    "middeck.core.thruster",
    "middeck.core.control",
    "middeck.core.allocation",
    "middeck.core.airfield",
}

# the part of the step a function belongs to (innermost listed caller wins)
PARTS = {
    "_jets_sum": "jets",
    "jets_at_arrays": "jets",
    "jets_at": "jets",
    "flyer_loads": "rigid body: right-hand sides",
    "flyer_rhs": "rigid body: right-hand sides",
    "rk4_finish": "rigid body: RK4 stages and update",
    "_servo_voltages": "actuators: servo voltages",
    "_thruster_wrench": "actuators: thrust wrench (3 per step)",
    "_advance_reference": "controller: reference",
    "_pid_channels": "controller: PID",
    "_allocate": "controller: allocation",
    "pid_integrate": "controller: anti-windup",
    "_accumulate": "metrics",
    "_reference_now": "metrics",
    "_sample": "sensor",
    "check_step": "checks",
}

OPS = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}
MATH = {"sqrt": "sqrt", "exp": "exp", "expm1": "exp", "acos": "trig", "erf": "exp", "log": "exp"}

# the closed-loop kernel's own lines, by the first line of each region (text -> part)
REGIONS = [
    ("# 1. sensor", "sensor"),
    ("# 2. controller", "controller: frame rotation"),
    ("# 3. voltages", "actuators: servo voltages"),
    ("# 4. actuators over the step", "actuators: valves, nozzle forces, lag, noise"),
    ("f_t0, t_t0 = _thruster_wrench(wrench, thrust0)", "jets"),
    ("if nw > 0:\n            dr1, dv1", "rigid body: right-hand sides"),
    ("# 5. record", "metrics"),
    ("f_tm, t_tm = _thruster_wrench", "rigid body: RK4 stages and update"),
]

counts: dict = defaultdict(Counter)
active = [False]
region_lines: list = []  # (first line, part) of the kernel's regions, filled by run()


def _part(frame) -> str:
    f = frame
    while f is not None:
        name = f.f_code.co_name
        if name in PARTS:
            return PARTS[name]
        if name == "closed_loop_kernel":
            part = "kernel prologue"
            for first, label in region_lines:
                if f.f_lineno >= first:
                    part = label
            return part
        f = f.f_back
    return "outside"


def _is_float(x) -> bool:
    import numpy as np

    return isinstance(x, (float, np.floating))


def _count(kind: str) -> None:
    if active[0]:
        counts[_part(sys._getframe(2))][kind] += 1


def _flop(op: str, a, b):
    if _is_float(a) or _is_float(b):
        _count(op)
    if op == "add":
        return a + b
    if op == "sub":
        return a - b
    if op == "mul":
        return a * b
    if op == "div":
        return a / b
    return a**b


def _select(fn):
    def wrapped(*args):
        if any(_is_float(a) for a in args):
            _count("select")
        return fn(*args)

    return wrapped


class _Math:
    """``math`` with its transcendental functions counted."""

    def __getattr__(self, name):
        f = getattr(math, name)
        if name in MATH:

            def wrapped(*args, _f=f, _k=MATH[name]):
                _count(_k)
                return _f(*args)

            return wrapped
        return f


class _Rewrite(ast.NodeTransformer):
    """``a op b`` -> ``_cnt_flop("op", a, b)``; ``x op= b`` -> ``x = _cnt_flop("op", x, b)``."""

    def visit_BinOp(self, node):
        self.generic_visit(node)
        if type(node.op) not in OPS:
            return node
        op = OPS[type(node.op)]
        return ast.copy_location(
            ast.Call(
                ast.Name("_cnt_flop", ast.Load()), [ast.Constant(op), node.left, node.right], []
            ),
            node,
        )

    def visit_AugAssign(self, node):
        self.generic_visit(node)
        if type(node.op) not in OPS:
            return node
        op = OPS[type(node.op)]
        load = ast.parse(ast.unparse(node.target), mode="eval").body
        value = ast.Call(
            ast.Name("_cnt_flop", ast.Load()), [ast.Constant(op), load, node.value], []
        )
        return ast.copy_location(ast.Assign([node.target], value), node)


class _Loader(importlib.machinery.SourceFileLoader):
    def get_code(self, fullname):
        tree = ast.parse(self.get_source(fullname), self.path)
        tree = ast.fix_missing_locations(_Rewrite().visit(tree))
        return compile(tree, self.path, "exec", dont_inherit=True)

    def exec_module(self, module):
        module.__dict__.update(
            _cnt_flop=_flop, min=_select(min), max=_select(max), abs=_select(abs)
        )
        super().exec_module(module)
        if hasattr(module, "math"):
            module.math = _Math()


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname not in COUNTED:
            return None
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        spec.loader = _Loader(fullname, spec.origin)
        return spec


class _CountingRng:
    def __init__(self, rng):
        self._rng = rng

    def standard_normal(self):
        _count("normal")
        return self._rng.standard_normal()


def run(steps: int = 4200, skip: int = 100, overrides: dict | None = None) -> dict:
    """Count steps ``skip .. steps`` of the preset's hold; returns flops per step by part.

    ``overrides`` (scenario keys, as ``middeck run --set``) change the preset, for example
    ``{"disturbances.air_jets.accuracy": "exact"}``.
    """
    os.environ["NUMBA_DISABLE_JIT"] = "1"
    if any(m.startswith("middeck") for m in sys.modules):
        raise RuntimeError("run in a fresh process: middeck is already imported")
    sys.dont_write_bytecode = True
    sys.meta_path.insert(0, _Finder())
    import numpy as np

    import middeck
    from middeck import params
    from middeck.engine import closed_loop as cl
    from middeck.engine.host import propagate_host
    from middeck.sim.loop import initial_loop_state

    text = open(cl.__file__).read()
    for marker, label in REGIONS:
        region_lines.append((text[: text.index(marker)].count("\n") + 1, label))
    s = middeck.preset(
        "dice-shuttle-1997", {**(overrides or {}), "simulation.duration_s": steps * 0.1}
    )
    hs, _ = propagate_host(params.host_config(s), steps, s.simulation.dt_s)
    p = params.flyer_params(s)
    act, ctl, names = params.loop_params(s)
    rng = np.random.default_rng(0)
    st = initial_loop_state(act, ctl, rng)
    st = st._replace(metrics=st.metrics.view(np.recarray))
    rec = cl.allocate_loop_records(1, len(names))
    crng = _CountingRng(rng)
    cl.closed_loop_kernel(st, 0, skip, 0.1, hs, p, act, ctl, crng, 1, rec, False, False)
    half = type(hs)(*(x[2 * skip :] if isinstance(x, np.ndarray) else x for x in hs))
    active[0] = True
    cl.closed_loop_kernel(
        st, skip, steps - skip, 0.1, half, p, act, ctl, crng, 1, rec, False, False
    )
    active[0] = False
    n = steps - skip
    return {part: {k: v / n for k, v in c.items()} for part, c in counts.items()}


def _report(per_part: dict) -> None:
    kinds = ["add", "sub", "mul", "div", "pow", "sqrt", "exp", "trig", "select", "normal"]
    print(f"{'part':45s}" + "".join(f"{k:>8s}" for k in kinds))
    tot = Counter()
    for part in sorted(per_part):
        c = per_part[part]
        tot.update(c)
        print(f"{part:45s}" + "".join(f"{c.get(k, 0):8.1f}" for k in kinds))
    print(f"{'total':45s}" + "".join(f"{tot.get(k, 0):8.1f}" for k in kinds))
    arith = sum(tot.get(k, 0) for k in ("add", "sub", "mul", "div", "pow"))
    trans = sum(tot.get(k, 0) for k in ("sqrt", "exp", "trig"))
    print(f"arithmetic flops per step {arith:.0f}; sqrt/exp/trig {trans:.1f} calls")


if __name__ == "__main__":
    args = sys.argv[1:]
    n = int(args.pop(0)) if args and args[0].isdigit() else 4200
    sets = {}
    for a in args:  # key=value, the value read as TOML (true, "exact", 1.5)
        import tomllib

        key, _, value = a.partition("=")
        sets[key] = tomllib.loads(f"v = {value}")["v"]
    _report(run(n, overrides=sets))
