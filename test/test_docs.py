"""The README and the MkDocs pages (docs/): short README, present-tense prose, generated tables that follow the code."""

from __future__ import annotations

import ast
import importlib.util
import io
import json
import re
import subprocess
import sys
import tokenize
from pathlib import Path
from types import ModuleType

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = REPO / "docs"
README_MAX_LINES = 220

# Narration of history, which belongs in CHANGELOG.md. Whole words, case-insensitive, in prose only.
# After a form of "be" ("is used to locate") the phrase describes a purpose, not a past habit.
NARRATION = re.compile(
    r"\bissues?\s*#?\s*\d+"                            # an issue number, singular or plural, with or without #
    r"|(?<!\bis )(?<!\bare )(?<!\bbe )(?<!\bbeen )(?<!\bbeing )\bused to\b"
    r"|\bnow\b"
    r"|\bwas\b"
    r"|\b(?:as|than|unlike|like) before\b"           # "as before", "faster than before"
    r"|\bbefore (?:this|that|these|the (?:change|fix|rewrite|layout|refactor|rework))\b"
    r"|\bbefore\s*[),;]",                            # "... the code before)"
    re.IGNORECASE,
)
_FENCE = re.compile(r"^(\s*)(```|~~~).*?^\1\2[ \t]*$", re.MULTILINE | re.DOTALL)
_FENCE_INFO = re.compile(r"^(\s*)```([^\n`]*)\n(.*?)^\1```[ \t]*$", re.MULTILINE | re.DOTALL)
_LIST_ITEM = re.compile(r"^\s*(?:[*+-]|\d+[.)])\s")
_INLINE = re.compile(r"`[^`\n]*`")
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)
_LINK_TARGET = re.compile(r"\]\([^)]*\)")


def split_indented_code(markdown: str) -> tuple[str, list[str]]:
    """(``markdown`` without its indented code blocks, the lines of those blocks).

    An indented code block starts after a blank line with 4 spaces (or a tab) and is not the continuation of
    a list item (a list item's following paragraphs are indented too, and they are prose).
    """
    kept: list[str] = []
    code: list[str] = []
    in_list = in_code = False
    previous_blank = True
    for line in markdown.split("\n"):
        indented = line.startswith(("    ", "\t")) and line.strip() != ""
        if in_code and (indented or not line.strip()):
            code.append(line)
            continue
        in_code = indented and previous_blank and not in_list
        if in_code:
            code.append(line)
            continue
        if line.strip():
            if _LIST_ITEM.match(line):
                in_list = True
            elif not line.startswith((" ", "\t")):
                in_list = False
        kept.append(line)
        previous_blank = not line.strip()
    return "\n".join(kept), [ln for ln in code if ln.strip()]


def prose(markdown: str) -> str:
    """``markdown`` without code (fenced, indented, inline), HTML comments and link targets."""
    text = _FENCE.sub("", markdown)
    text = _COMMENT.sub("", text)
    text = split_indented_code(text)[0]
    text = _INLINE.sub("", text)
    return _LINK_TARGET.sub("]", text)


def narration(markdown: str) -> list[str]:
    """The narrating phrases in the prose of ``markdown`` (empty: none)."""
    return [m.group(0) for m in NARRATION.finditer(prose(markdown))]


def pages() -> list[Path]:
    return [README] + sorted(DOCS.glob("**/*.md"))


def _hooks() -> ModuleType:
    spec = importlib.util.spec_from_file_location("tether_sim_docs_hooks", DOCS / "hooks.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# --- the README -----------------------------------------------------------------------------------------------

def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move detail to docs/"


def test_readme_opens_with_make_demo_and_make_test():
    lines = README.read_text(encoding="utf-8").splitlines()
    head = [ln for ln in lines[:8] if ln.strip() and not ln.startswith(("#", "```"))]
    assert head[0].startswith("make demo"), head
    assert head[1].startswith("make test"), head


def test_console_scripts_name_their_path():
    """A console script in a command of the README or docs/ is .venv/bin/X or ros2 run tether_sim X (a bare name
    resolves on neither the pip path nor a sourced ROS workspace)."""
    scripts = ("tether-sim", "simulator", "density_model", "monitor", "bringup", "recorder", "replay", "controller",
               "scene", "foxglove_bridge")
    bare = re.compile(r"^\s*(?:\$ )?(" + "|".join(re.escape(s) for s in scripts) + r")\b")
    for page in pages():
        text = page.read_text(encoding="utf-8")
        blocks = [m.group(3) for m in _FENCE_INFO.finditer(text) if m.group(2).strip() in ("", "sh", "bash", "shell")]
        lines = [ln for b in blocks for ln in b.splitlines()] + split_indented_code(_FENCE.sub("", text))[1]
        for line in lines:
            assert not bare.match(line), f"{page.name}: bare console script: {line!r}"


def test_readme_library_snippet_runs():
    """The README's Python block runs as written and prints the paper's first crossing."""
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    assert blocks, "README has no Python snippet"
    out = subprocess.run([sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=300,
                         cwd=REPO, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[0].startswith("8.5806"), out.stdout


def test_readme_links_resolve():
    text = README.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#\s]+)\)", text):
        if "://" not in target:
            assert (REPO / target).exists(), f"README links to a missing file: {target}"


# --- no narration ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text", [
    "The batch's default step is now 10 deg.",
    "This was measured on issue " "9's code.",
    "It used to take 2 s.",
    "Issues " "10 and 11 ask for it.",
    "Faster than before.",
    "The code before this change took 64 s.",
    "See issue " "#12.",
    "* a list item\n\n    whose indented paragraph says it was different\n",
])
def test_narration_is_found(text):
    assert narration(text), text


@pytest.mark.parametrize("text", [
    "Before the first step the simulator waits for its subscribers.",
    "The root is used to locate the crossing.",
    "A known issue of rclpy: `ros2 topic echo` needs the type.",
    "The option `--now` and the code `x = 1  # was` are code.",
    "```sh\necho now\n```\n",
    "Text.\n\n    indented code: was now\n",
    "* a list item\n\n    continued prose of the item, an indented paragraph\n",
    "<!-- a comment that was written now -->",
    "Nowhere, snow, wasp, Washington.",
])
def test_present_tense_is_not_narration(text):
    assert not narration(text), text


def test_readme_and_docs_explain_the_present():
    """README.md and docs/*.md carry no issue numbers and no narrated history (that is CHANGELOG.md's job)."""
    found = {str(p.relative_to(REPO)): narration(p.read_text(encoding="utf-8")) for p in pages()}
    found = {k: v for k, v in found.items() if v}
    assert not found, found


# Narration in code: an issue number, or the phrase for a past habit, in a comment or docstring.
CODE_NARRATION = re.compile(
    r"\bissues?\s*#?\s*\d+"
    r"|(?<!\bis )(?<!\bare )(?<!\bbe )(?<!\bbeen )(?<!\bbeing )\bused to\b",
    re.IGNORECASE,
)
CODE_ROOTS = ("tether_sim", "test", "benchmarks")


def code_narration(source: str) -> list[tuple[int, str]]:
    """(line, text) of every comment (found with tokenize) and docstring (module, class, function) of ``source``
    that cites an issue number or narrates a past habit; other strings (messages, test data) are code, not prose."""
    found: list[tuple[int, str]] = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT and CODE_NARRATION.search(tok.string):
            found.append((tok.start[0], tok.string))
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                for i, line in enumerate(first.value.value.splitlines()):
                    if CODE_NARRATION.search(line):
                        found.append((first.lineno + i, line.strip()))
    return sorted(found)


@pytest.mark.parametrize("source", [
    "x = 1  # see issue " "9\n",
    "# Issues " "10 and 11\n",
    '"""Module (issue ' '#12)."""\n',
    'def f():\n    """It used to return None."""\n',
    'class C:\n    """The bound of issue ' '10."""\n',
    'async def g():\n    """Refused.\n\n    Was a traceback in issue ' '11.\n    """\n',
])
def test_code_narration_is_found(source):
    assert code_narration(source), source


@pytest.mark.parametrize("source", [
    'x = "see issue ' '9"  # a message, not prose\n',
    'def f():\n    """The root is used to locate the crossing."""\n',
    "# the tissue 9 layers\n",
    'def f():\n    return 1\n\n\n"""not a docstring: issue ' '9"""\n',
])
def test_present_tense_code_is_not_narration(source):
    assert not code_narration(source), source


def test_code_comments_and_docstrings_explain_the_present():
    """No comment or docstring in tether_sim/, test/ or benchmarks/ cites an issue or narrates a past habit."""
    found = {}
    for root in CODE_ROOTS:
        for path in sorted((REPO / root).glob("**/*.py")):
            hits = code_narration(path.read_text(encoding="utf-8"))
            if hits:
                found[str(path.relative_to(REPO))] = hits
    assert not found, found


# --- generated tables -----------------------------------------------------------------------------------------

def test_every_marker_renders_and_unknown_markers_fail():
    hooks = _hooks()
    for page in DOCS.glob("**/*.md"):
        rendered = hooks.render(page.read_text(encoding="utf-8"), page.name)
        assert "<!-- table:" not in rendered and "<!-- value:" not in rendered, page
    with pytest.raises(ValueError, match="no-such-table"):
        hooks.render("<!-- table: no-such-table -->")
    with pytest.raises(ValueError, match="no.such"):
        hooks.render("x <!-- value: no.such --> y")
    with pytest.raises(ValueError, match="img.sweep_nrlmsis.no_such_key"):
        hooks.render("<!-- value: img.sweep_nrlmsis.no_such_key -->")
    with pytest.raises(ValueError, match="format"):
        hooks.render("<!-- value: img.sweep_nrlmsis.points %%bad -->")
    with pytest.raises(ValueError, match="takes no format"):
        hooks.render("<!-- value: bag.theta .1f -->")
    summary = json.loads((DOCS / "img" / "sweep_nrlmsis.json").read_text(encoding="utf-8"))
    share = summary["floquet_comparison"]["crossing_agreement"]
    assert hooks.render("<!-- value: img.sweep_nrlmsis.floquet_comparison.crossing_agreement .1% -->") == \
        f"{100 * share:.1f}%"
    assert hooks.render("<!-- value: img.sweep_nrlmsis.points -->") == str(
        json.loads((DOCS / "img" / "sweep_nrlmsis.json").read_text(encoding="utf-8"))["points"])


def test_topic_and_parameter_tables_cover_the_code():
    """The rendered node page has a row for every topic of TOPICS and every parameter of PARAMS."""
    from tether_sim.config.schema import PARAMS
    from tether_sim.topics import TOPICS

    hooks = _hooks()
    text = hooks.render((DOCS / "nodes.md").read_text(encoding="utf-8"))
    for t in TOPICS:
        pkg, _, name = t.type.split("/")
        assert f"| `{t.name}` | {pkg}/{name} |" in text, t.name
    for p in PARAMS:
        assert f"| `{p.name}` |" in text, p.name


def test_reference_bag_numbers_come_from_the_bag():
    """The reference-bag table and values are the bag's own (read with rosbags, independently of tether_sim)."""
    from rosbags.rosbag2 import Reader

    hooks = _hooks()
    bag = REPO / "bags" / "reference" / "paper_fig4"
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
    table = hooks.render("<!-- table: reference-bag -->")
    for topic, n in counts.items():
        assert re.search(rf"\| `{re.escape(topic)}` \| [^|]+ \| {n} \|", table), (topic, n)
    assert hooks.render("<!-- value: bag.size_mb -->") == f"{size / 1e6:.2f} MB"
    assert hooks.render("<!-- value: bag.theta -->") == str(counts["/tether/theta"])


def test_node_parameter_file_lists_every_node_that_declares_schema_parameters():
    """Every node module that declares schema parameters is in the generator's list (so in the table)."""
    spec = importlib.util.spec_from_file_location("gen_node_parameters", DOCS / "gen_node_parameters.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    declaring = {p.stem for p in (REPO / "tether_sim" / "nodes").glob("*.py")
                 if p.stem not in ("params", "runner") and "declare_schema_parameters" in p.read_text(encoding="utf-8")}
    assert declaring == set(gen.NODES), declaring ^ set(gen.NODES)
    assert set(_hooks().node_parameters()) == set(gen.NODES)


def test_node_parameter_file_equals_the_nodes(domain_id):
    """docs/data/node_parameters.json is what the nodes declare (regenerate: docs/gen_node_parameters.py)."""
    spec = importlib.util.spec_from_file_location("gen_node_parameters", DOCS / "gen_node_parameters.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    committed = gen.OUT.read_text(encoding="utf-8")
    fresh = gen.text(gen.declared(domain_id))
    assert committed == fresh, "docs/data/node_parameters.json is stale: run docs/gen_node_parameters.py"


def test_runtime_parameter_list_is_the_simulators():
    """The runtime list the docs read from the simulator's source is the one the simulator applies at once."""
    from tether_sim.nodes.simulator import RUNTIME

    assert set(_hooks().simulator_runtime()) == set(RUNTIME)
