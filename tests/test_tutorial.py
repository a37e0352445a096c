"""docs/tutorial.md cannot rot: every ```python block runs, in order, in one namespace, in an empty
folder, and every ```text block right after a python block is exactly what that block printed --
except a number the tutorial writes ``A±B``, which matches a printed number within B of A.

``A±B`` is for switching quantities (TDPA's damping turns on and off; a packet is played or dropped)
whose digits depend on the machine: another CPU, libm or numpy build computes the time-only signals
with other last bits, and TDPA's switching amplifies them (issue 24: 5.83 N on one machine for 5.53 N
on another).  A is this machine's value, B the bound ``tests/last_bits.py`` derives from that number's
spread when every signal value is moved by -1/0/+1 ulp, 200 perturbations: the larger of 4 sqrt(2)
times its standard deviation and its largest distance from A, rounded up to one digit
(``last_bits.tolerance``; the table is in that file).  tests/test_last_bits.py checks that the
perturbed runs stay within B, and that every number the tutorial writes exactly does not move."""

from __future__ import annotations

import contextlib
import io
import re
import warnings
from pathlib import Path

import pytest

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"
_FENCE = re.compile(r"^```([^\n]*)\n(.*?)^```[ \t]*$", re.M | re.S)
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_PLUS_MINUS = re.compile(rf"({_NUMBER})±({_NUMBER})")


def matches(printed: str, expected: str) -> bool:
    """``printed`` is ``expected``, character for character, except that a number written ``A±B`` in
    ``expected`` matches any number within B of A (on its line, runs of spaces match any run: the
    printed number's width differs from ``A±B``'s)."""
    if "±" not in expected:
        return printed == expected
    got, want = printed.split("\n"), expected.split("\n")
    if len(got) != len(want):
        return False
    for g, w in zip(got, want, strict=True):
        if "±" not in w:
            if g != w:
                return False
            continue
        parts = _PLUS_MINUS.split(w)          # text, A, B, text, A, B, ..., text
        texts, bounds = parts[0::3], list(zip(parts[1::3], parts[2::3], strict=True))
        pattern = f"({_NUMBER})".join(re.sub(r"(\\ )+", " +", re.escape(t)) for t in texts)
        m = re.fullmatch(pattern, g)
        if m is None or not all(abs(float(x) - float(a)) <= float(b)
                                for x, (a, b) in zip(m.groups(), bounds, strict=True)):
            return False
    return True


def tutorial_blocks(text: str) -> list[dict]:
    """The fenced blocks of the tutorial: ``{"info", "code", "expected"}`` for each python block,
    ``expected`` the text block that directly follows it (only blank lines between), else None."""
    fences = [(m.group(1).strip(), m.group(2), m.start(), m.end()) for m in _FENCE.finditer(text)]
    out = []
    for i, (info, code, _, end) in enumerate(fences):
        if not info.startswith("python"):
            continue
        expected = None
        if i + 1 < len(fences):
            nxt_info, nxt_code, nxt_start, _ = fences[i + 1]
            if nxt_info == "text" and text[end:nxt_start].strip() == "":
                expected = nxt_code
        out.append({"info": info, "code": code, "expected": expected,
                    "line": text.count("\n", 0, fences[i][2]) + 1})
    return out


BLOCKS = tutorial_blocks(TUTORIAL.read_text(encoding="utf-8"))
MAIN = [b for b in BLOCKS if b["info"] == "python"]


def _run(block: dict, ns: dict) -> None:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(compile(block["code"], f"{TUTORIAL.name}:{block['line']}", "exec"), ns)
    if block["expected"] is not None:
        assert matches(buf.getvalue(), block["expected"]), (
            f"docs/tutorial.md line {block['line']}: printed\n{buf.getvalue()}\nthe tutorial says\n"
            f"{block['expected']}")


def test_the_tutorial_has_what_the_issue_asks():
    assert not [b["info"] for b in BLOCKS if b["info"] != "python"]      # nothing is left unrun
    assert sum(b["expected"] is not None for b in MAIN) >= 10            # most blocks show their output
    code = "".join(b["code"] for b in MAIN)
    for what in ('simulate("contact")', '"asmc.K_d"', '"free-friction"', '"dob.enabled"',
                 "uwteleop.montecarlo(", '"planar2-contact"', '"channel.delay_fwd"',
                 '"channel.passivity"', '"report"'):
        assert what in code, what


@pytest.fixture(scope="module")
def namespace(tmp_path_factory):
    return {"__name__": "tutorial", "_cwd": tmp_path_factory.mktemp("tutorial")}


def test_every_python_block_runs_and_prints_what_the_tutorial_says(namespace, monkeypatch):
    pytest.importorskip("xarray", reason="section 4 needs the [studies] extra")
    pytest.importorskip("pinocchio", reason="section 5 needs the [arms] extra")
    pytest.importorskip("bokeh", reason="section 7 needs the [app] extra")
    monkeypatch.chdir(namespace["_cwd"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for block in MAIN:
            _run(block, namespace)
    # the files the tutorial says it writes
    assert (namespace["_cwd"] / "contact.png").stat().st_size > 10_000
    assert (namespace["_cwd"] / "runs" / "contact" / "report.html").is_file()

