"""The bad-input corpus: every malformed file, every command, one clear error line, nothing written.

Each file in ``tests/bad_inputs`` states what is wrong (``# wrong:``) and the key path the error
must name (``# key:``); sweep files say ``# kind: sweep``. Optional: ``# says:`` a phrase the
message must hold (the reason or the allowed range), ``# errors: N`` how many problems
``middeck check`` lists (one ``error:`` line each; every other command prints the first only).
Files under ``tests/bad_inputs/files/`` are what some cases name (``extends``, ``base``, ``csv``).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from middeck import cli

CORPUS = sorted((Path(__file__).parent / "bad_inputs").glob("*.toml"))


def _meta(path: Path) -> dict:
    text = path.read_text(errors="replace")
    says = re.search(r"^# says: (.*)$", text, re.M)
    errors = re.search(r"^# errors: (\d+)$", text, re.M)
    return {
        "wrong": re.search(r"^# wrong: (.*)$", text, re.M).group(1),
        "key": re.search(r"^# key: ?(.*)$", text, re.M).group(1).strip(),
        "kind": "sweep" if re.search(r"^# kind: sweep$", text, re.M) else "scenario",
        "says": says.group(1).strip() if says else None,
        "errors": int(errors.group(1)) if errors else 1,
    }


def test_the_corpus_is_large_and_documented():
    assert len(CORPUS) >= 150
    for f in CORPUS:
        assert _meta(f)["wrong"]


def _commands(kind: str, f: Path, out: Path) -> list[list[str]]:
    if kind == "sweep":
        return [["sweep", str(f), "--out", str(out / "store.zarr"), "--quiet"], ["check", str(f)]]
    return [
        ["check", str(f)],
        ["survey", str(f), "--out", str(out / "o")],
        ["run", str(f), "--out", str(out / "o")],
        ["report", str(f), "--out", str(out / "o")],
    ]


def check_rejected(argv, meta, out_dir, capsys):
    """Exit 2, ``error:`` lines only (one, or one per problem for check), naming the key;
    nothing created in ``out_dir`` (where the commands were told to write)."""
    code = cli.main(argv)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    n = meta["errors"] if argv[0] == "check" else 1
    assert code == 2, (argv, err)
    assert len(lines) == n and all(ln.startswith("error: ") for ln in lines), (argv, err)
    assert "Traceback" not in err and out == ""
    key = meta["key"]
    if key:
        assert lines[0].startswith(f"error: {key}"), (argv, lines[0])
    else:
        assert "line" in lines[0], lines[0]
    if meta["says"]:
        assert meta["says"] in lines[0], (argv, lines[0])
    assert len(lines[0]) < 1000, "an error line is a line, not a page"
    assert not any(out_dir.iterdir()), f"{argv} wrote {list(out_dir.iterdir())}"
    return lines


@pytest.mark.parametrize("path", CORPUS, ids=[p.stem for p in CORPUS])
def test_every_command_rejects_the_file_clearly(path, tmp_path, capsys):
    meta = _meta(path)
    for argv in _commands(meta["kind"], path, tmp_path):
        check_rejected(argv, meta, tmp_path, capsys)


# --------------------------------------------------------------------------- generated inputs
# Files that are not TOML text, or too big to commit, are made here; each goes through every
# command like a corpus file. (key "" means: the error names the file and says "line" or the
# reason in ``says``.)
BIG = 10_000_001  # one byte over the 10 MB limit
SCENARIO = 'extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = 300.0\n'
SWEEP_TEXT = 'base = "dice-shuttle-1997"\nruns = 2\n'


def _utf16(folder, kind):
    text = SWEEP_TEXT if kind == "sweep" else SCENARIO
    p = folder / "utf16.toml"
    p.write_bytes(text.encode("utf-16"))  # with its byte-order mark
    return p


def _big(folder, kind):
    p = folder / "big.toml"
    text = SWEEP_TEXT if kind == "sweep" else SCENARIO
    p.write_bytes((text + "# " + "x" * BIG + "\n").encode())
    return p


def _big_extends(folder, kind):
    (folder / "big_base.toml").write_bytes(b"# " + b"x" * BIG + b"\n")
    p = folder / "s.toml"
    p.write_text('base = "big_base.toml"\n' if kind == "sweep" else 'extends = "big_base.toml"\n')
    return p


def _big_csv(folder, kind):
    (folder / "t.csv").write_bytes(b"valve_position_cm,reading_g\n" + b"0.0,1.9\n" * 1_300_000)
    p = folder / "s.toml"
    p.write_text(SCENARIO + '[thrusters.force_curve]\ncsv = "t.csv"\n')
    return p


def _long_csv_field(folder, kind):
    (folder / "t.csv").write_text("valve_position_cm,reading_g\n0.0," + "1" * 200_000 + "\n")
    p = folder / "s.toml"
    p.write_text(SCENARIO + '[thrusters.force_curve]\ncsv = "t.csv"\n')
    return p


def _passwd_csv(folder, kind):
    (folder / "passwd.csv").symlink_to("/etc/passwd")  # a .csv name for a foreign file
    p = folder / "s.toml"
    p.write_text(SCENARIO + '[thrusters.force_curve]\ncsv = "passwd.csv"\n')
    return p


def _fifo(folder, kind):
    p = folder / "pipe.toml"
    os.mkfifo(p)  # opening it for reading would wait for a writer for ever
    return p


def _directory(folder, kind):
    p = folder / "dir.toml"
    p.mkdir()
    return p


GENERATED = {
    # name: (maker, kinds, key ("{path}" for the file itself), says)
    "utf16_bom": (_utf16, ("scenario", "sweep"), "{path}", "UTF-16"),
    "larger_than_10_MB": (_big, ("scenario", "sweep"), "{path}", "larger than 10 MB"),
    "extends_or_base_larger_than_10_MB": (
        _big_extends,
        ("scenario", "sweep"),
        "",
        "larger than 10 MB",
    ),
    "csv_larger_than_10_MB": (_big_csv, ("scenario",), "thrusters.force_curve.csv", "10 MB"),
    "csv_field_beyond_the_csv_limit": (
        _long_csv_field,
        ("scenario",),
        "thrusters.force_curve.csv",
        "longer than 131072 characters",
    ),
    "csv_symlink_to_etc_passwd": (
        _passwd_csv,
        ("scenario",),
        "thrusters.force_curve.csv",
        "cannot read 'passwd.csv'",
    ),
    "fifo": (_fifo, ("scenario", "sweep"), "{path}", "not a regular file"),
    "directory": (_directory, ("scenario", "sweep"), "{path}", "not a regular file"),
    "dev_zero": (lambda folder, kind: Path("/dev/zero"), ("scenario",), "/dev/zero", "regular"),
    "missing_file": (
        lambda folder, kind: folder / "absent.toml",
        ("scenario", "sweep"),
        "{path}",
        "No such file",
    ),
}


GENERATED_CASES = [(name, kind) for name in sorted(GENERATED) for kind in GENERATED[name][1]]


@pytest.mark.parametrize(
    "name, kind", GENERATED_CASES, ids=[f"{n}-{k}" for n, k in GENERATED_CASES]
)
def test_generated_inputs_are_rejected_by_every_command(name, kind, tmp_path, capsys):
    maker, _, key, says = GENERATED[name]
    folder = tmp_path / "in"
    folder.mkdir()
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    path = maker(folder, kind)
    meta = {"key": key.format(path=path), "says": says, "errors": 1}
    if name.startswith("extends_or_base"):
        meta["key"] = "base" if kind == "sweep" else "extends"
    if not meta["key"]:
        meta["key"] = "-"  # (never used: every generated case names its key)
    for argv in _commands(kind, path, out_dir):
        lines = check_rejected(argv, meta, out_dir, capsys)
        assert "root:" not in lines[0] and "passwd'" not in lines[0]  # nothing foreign shown


def test_dev_zero_as_a_sweep_file_is_one_line(tmp_path, capsys):
    argv = ["sweep", "/dev/zero", "--out", str(tmp_path / "s.zarr"), "--quiet"]
    lines = check_rejected(
        argv, {"key": "/dev/zero", "says": "regular", "errors": 1}, tmp_path, capsys
    )
    assert lines == ["error: /dev/zero: cannot read sweep file (not a regular file)"]


def _bounded_cases(folder):
    """Files named on the command line outside the corpus: (argv, key, phrase) for each."""
    utf16 = folder / "env16.toml"
    utf16.write_bytes("[envelope]\n".encode("utf-16"))
    latin = folder / "samples.txt"
    latin.write_bytes("0 0 0 1 0 0 # caf\xe9\n".encode("latin-1"))
    big = folder / "big.toml"
    with open(big, "wb") as f:  # sparse: 10 MB + 1 byte of zeros, no disk used
        f.truncate(10_000_001)
    txt = folder / "table.txt"
    txt.write_text("valve_position_cm,reading_g\n0,1\n")
    verify = ["verify", "--preset", "dice-shuttle-1997", "--quiet", "--envelope"]
    return [
        ([*verify, "/dev/zero"], "--envelope", "not a regular file"),
        ([*verify, str(utf16)], "--envelope", "UTF-16"),
        ([*verify, str(big)], "--envelope", "larger than 10 MB"),
        ([*verify, str(folder)], "--envelope", "not a regular file"),
        (["fit-air-system", "--table", "/dev/zero"], "--table", "must name a .csv file"),
        (["fit-air-system", "--table", str(txt)], "--table", "must name a .csv file"),
        (["airflow", "import", "/dev/zero"], "/dev/zero", "not a regular file"),
        (["airflow", "import", str(latin)], str(latin), "not UTF-8"),
    ]


def test_files_named_on_the_command_line_are_read_with_bounds(tmp_path, capsys):
    """--envelope, --table and airflow import's samples: the bounds of every text file."""
    folder = tmp_path / "in"
    folder.mkdir()
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for argv, key, says in _bounded_cases(folder):
        if argv[0] == "verify":
            argv = [*argv, "--out", str(out_dir / "v")]
        elif argv[0] == "airflow":
            argv = [*argv, "--out", str(out_dir / "field.nc")]
        check_rejected(argv, {"key": key, "says": says, "errors": 1}, out_dir, capsys)


def test_a_utf8_byte_order_mark_is_accepted(tmp_path, capsys):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + SCENARIO.encode())
    assert cli.main(["check", str(p)]) == 0 and capsys.readouterr().out == "ok\n"


def test_check_lists_every_problem_and_other_commands_the_first(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(
        'extends = "dice-shuttle-1997"\n[orbit]\naltitude_km = 50.0\nbeta_deg = 100.0\n'
        "[cabin]\npressure_psi = -1.0\n[host]\nmas_kg = 1.0\n"
    )
    assert cli.main(["check", str(p)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [
        "error: orbit.altitude_km: must be greater than 119 (got 50.0)",
        "error: orbit.beta_deg: must be less than or equal to 90 (got 100.0)",
        "error: host.mas_kg: unknown key 'mas_kg'; did you mean 'host.mass_kg'?",
        "error: cabin.pressure_psi: must be greater than 0 (got -1.0)",
    ]
    assert cli.main(["survey", str(p), "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [lines[0]]  # no "[and 3 more]"


def test_messages_name_non_ascii_keys_exactly(capsys):
    argv = ["check", "--preset", "dice-shuttle-1997", "--set", "orbit.altitude_km=300"]
    assert cli.main(argv) == 0
    capsys.readouterr()
    f = Path(__file__).parent / "bad_inputs" / "msg_non_ascii_key.toml"
    assert cli.main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "error: orbit.\u0430ltitude_km: unknown key '\u0430ltitude_km' (its '\u0430' is U+0430 "
        "cyrillic small letter a, not ASCII); did you mean 'orbit.altitude_km'?"
    )


@pytest.mark.parametrize("name", ["range_altitude_119", "toml_double_equals", "sweep_unknown_key"])
def test_a_real_process_prints_no_traceback(name, tmp_path):
    f = Path(__file__).parent / "bad_inputs" / f"{name}.toml"
    argv = _commands(_meta(f)["kind"], f, tmp_path)[0]
    p = subprocess.run([sys.executable, "-m", "middeck.cli", *argv], capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


def test_unwritable_out_is_refused_before_anything_runs(tmp_path, capsys):
    for out in ("/proc/middeck-cannot-write/out", str(tmp_path / "file.txt" / "sub")):
        (tmp_path / "file.txt").write_text("x")
        code = cli.main(["survey", "--preset", "dice-shuttle-1997", "--out", out])
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("error: --out") and len(err.strip().splitlines()) == 1


def test_the_reliability_counts_are_current():
    """docs/reliability.md states the corpus and its invocations: they match the tests."""
    doc = (Path(__file__).parents[1] / "docs" / "reliability.md").read_text()
    kinds = [_meta(f)["kind"] for f in CORPUS]
    n_sweep = kinds.count("sweep")
    n_scen = len(kinds) - n_sweep
    corpus_calls = 4 * n_scen + 2 * n_sweep
    generated = [(name, kind) for name, (_, ks, _, _) in GENERATED.items() for kind in ks]
    gen_calls = sum(4 if kind == "scenario" else 2 for _, kind in generated) + 1  # + /dev/zero
    n_gen = len(generated) + 1
    assert f"{len(CORPUS)} files: {n_scen} scenarios, {n_sweep} sweeps" in doc
    assert f"{corpus_calls} invocations" in doc
    assert f"{n_gen} inputs, {gen_calls} invocations" in doc
    total = corpus_calls + gen_calls
    assert f"{len(CORPUS) + n_gen} inputs ({len(CORPUS)} corpus files and {n_gen} generated" in doc
    assert f"{total} command invocations" in doc and f"| {total} |" in doc
