"""The console samples of the README and docs/ are real output (issue 25, item 1).

Every ``$ middeck ...`` line of a ``console`` block that is followed by output lines is run, and
each sample line must match a line of the real output: the same words, and every number within
2 % relative (the samples are rounded; seeded runs repeat exactly, so 2 % is the rounding and
no more). A ``$ middeck show ... > FILE`` line is run too, for the commands after it.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from middeck import cli

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
REL = 0.02


def console_samples(path: Path):
    """(command, [sample output lines], redirect) of every command of the file's console blocks."""
    out, block = [], None
    for line in path.read_text().splitlines():
        if line.startswith("```console"):
            block = []
            continue
        if block is not None and line.startswith("```"):
            out.extend(block)
            block = None
            continue
        if block is None:
            continue
        if block and block[-1][0].endswith("\\"):  # a command continued on the next line
            block[-1][0] = block[-1][0][:-1].rstrip() + " " + line.split("  #")[0].strip()
        elif line.startswith("$ "):
            block.append([line[2:].split("  #")[0].strip(), []])
        elif block and line.strip():
            block[-1][1].append(line)
    return out


def _skeleton(line: str) -> str:
    return " ".join(NUMBER.sub("#", line).split())


def _matches(sample: str, real: str) -> bool:
    if _skeleton(sample) != _skeleton(real):
        return False
    for a, b in zip(NUMBER.findall(sample), NUMBER.findall(real), strict=True):
        x, y = float(a), float(b)
        if abs(x - y) > REL * max(abs(x), abs(y)) and not (x == 0 == y):
            return False
    return True


def _argv(command: str) -> tuple[list[str], str | None]:
    words = shlex.split(command)
    redirect = None
    if ">" in words:
        i = words.index(">")
        redirect, words = words[i + 1], words[:i]
    assert words[0] == "middeck", command
    args = [str(ROOT / w) if (ROOT / w).is_file() and "/" in w else w for w in words[1:]]
    return args, redirect


DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SAMPLES = [
    (p.relative_to(ROOT).as_posix(), cmd, lines)
    for p in DOCS
    for cmd, lines in console_samples(p)
    if cmd.startswith("middeck ") and (lines or " > " in cmd)
]


def test_the_samples_are_found():
    # the README shows the step run, fit-thruster, presets and check with their output
    shown = [cmd for f, cmd, lines in SAMPLES if f == "README.md" and lines]
    assert any("--step x=0.5" in c for c in shown) and any("fit-thruster" in c for c in shown)
    assert len(shown) >= 4


def test_a_drifted_sample_is_caught():
    # the README's step sample before this test existed: overshoot 1.1 mm, torque margins 996/451
    real = "  authority margin  force x 2.25  y > 1000  z 12.4;  torque x > 1000  y 318  z 118"
    old = "  authority margin  force x 2.25  y > 1000  z 12.4;  torque x 996  y 451  z 118"
    assert not _matches(old, real) and _matches(real, real)
    assert not _matches(
        "  settling 62.6 s, overshoot 1.1 mm", "  settling 62.5 s, overshoot 0.4 mm"
    )
    assert _matches("  settling 62.6 s, overshoot 0.4 mm", "  settling 62.5 s, overshoot 0.4 mm")


@pytest.mark.parametrize("doc", sorted({f for f, _, _ in SAMPLES}))
def test_console_samples_are_real_output(doc, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for f, command, lines in SAMPLES:
        if f != doc:
            continue
        args, redirect = _argv(command)
        code = cli.main(args)
        out = capsys.readouterr().out
        assert code in (0, 1), (command, code)
        if redirect:
            Path(redirect).write_text(out)
        real = out.splitlines()
        for sample in lines:
            assert any(_matches(sample, r) for r in real), (
                f"{doc}: `{command}` no longer prints\n  {sample}\nit prints:\n" + out
            )
