"""MkDocs hooks: the parts of the docs that are generated from the code and results, so they cannot go stale.

* ``<!-- ftws:cli -->`` becomes the command-line reference, read from ``ftws.cli.main.build_parser()``.
* ``<!-- ftws:include PATH -->`` becomes the markdown file PATH (relative to the repository root, e.g. a
  table under ``results/``); ``<!-- ftws:tables PATH -->`` only its table lines.
* The figures under ``results/`` are published at ``results/...`` in the site, so pages link them with
  the same relative paths as the README does; ``CONTRIBUTING.md`` becomes ``contributing.md``.
* The build fails (a warning, fatal under ``--strict``) when a name of ``ftws.__all__`` is missing from
  the API reference, or a subcommand from the README's command table.
"""

from __future__ import annotations

import argparse
import html
import logging
import re
from pathlib import Path

from mkdocs.structure.files import File

import ftws
from ftws.cli.main import build_parser

log = logging.getLogger("mkdocs.hooks.ftws")
ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ("results/**/*.png",)
MARKER = re.compile(r"<!-- ftws:(cli|include|tables)\s*(\S*)\s*-->")
PLACEHOLDERS = {
    # Written in another branch; until it lands, the nav entry points at this short page.
    "adding-a-map.md": "# Adding a map\n\nHow to add a new kind of map to ftws: this page is being written.\n",
}


# ----------------------------------------------------------------- files
def on_files(files, config):
    for pattern in PUBLISHED:
        for path in sorted(ROOT.glob(pattern)):
            uri = path.relative_to(ROOT).as_posix()
            if files.get_file_from_path(uri) is None:
                files.append(File.generated(config, uri, abs_src_path=str(path)))
    contributing = (ROOT / "CONTRIBUTING.md").read_text()
    # CONTRIBUTING.md links from the repository root; in the site it sits beside the other pages.
    contributing = re.sub(r"\]\(docs/", "](", contributing).replace("](README.md)", "](index.md)")
    files.append(File.generated(config, "contributing.md", content=contributing))
    for uri, text in PLACEHOLDERS.items():
        if files.get_file_from_path(uri) is None:
            files.append(File.generated(config, uri, content=text))
    return files


# ------------------------------------------------------------- markdown
def on_page_markdown(markdown, page, config, files):
    def replace(match):
        what, arg = match.group(1), match.group(2)
        if what == "cli":
            return cli_reference(build_parser())
        text = (ROOT / arg).read_text()
        if what == "tables":
            text = "\n".join(line for line in text.splitlines() if line.startswith("|"))
        return text

    markdown = MARKER.sub(replace, markdown)
    if page.file.src_uri == "api.md":
        check_api(markdown)
    return markdown


def on_page_content(output, page, config, files):
    # The docstrings use Sphinx roles (:func:`x`) and literal-block markers ("Example::"); in this
    # site the roles are plain code and the block is markdown's indented code block.
    output = re.sub(r":(?:func|class|mod|data|meth|attr|obj):(?=<code>|<a )", "", output)
    return re.sub(r"::</p>", ":</p>", output)


def on_post_build(config):
    check_readme_commands()


# ---------------------------------------------------------- CLI reference
def _help(action: argparse.Action) -> str:
    if action.help is None or action.help == argparse.SUPPRESS:
        return ""
    params = dict(vars(action), prog="ftws")
    for name, value in list(params.items()):
        if hasattr(value, "__name__"):
            params[name] = value.__name__
    if params.get("choices") is not None:
        params["choices"] = ", ".join(map(str, params["choices"]))
    return action.help % params


def _invocation(action: argparse.Action) -> str:
    if not action.option_strings:
        return action.metavar or action.dest
    if action.nargs == 0:
        return ", ".join(action.option_strings)
    metavar = action.metavar
    if metavar is None:
        metavar = "{" + ",".join(map(str, action.choices)) + "}" if action.choices else action.dest.upper()
    if isinstance(metavar, tuple):
        metavar = " ".join(metavar)
    elif action.nargs not in (None, 1, "?"):
        metavar = f"{metavar} [{metavar} ...]" if action.nargs in ("*", "+") else " ".join([metavar] * action.nargs)
    return ", ".join(f"{opt} {metavar}" for opt in action.option_strings)


def _escape(text: str) -> str:
    """Help text as table-cell markdown: no HTML read into ``<name>``, no cell break at ``|``."""
    return html.escape(text, quote=False).replace("|", r"\|").replace("\n", " ")


def _options_table(parser: argparse.ArgumentParser) -> str:
    rows = ["| argument | meaning |", "|---|---|"]
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        invocation = _invocation(action).replace("|", r"\|")  # a code span: no HTML escapes
        rows.append(f"| `{invocation}` | {_escape(_help(action))} |")
    return "\n".join(rows) if len(rows) > 2 else "No options besides `--help`."


def _subcommands(parser: argparse.ArgumentParser):
    """(name, aliases, parser) of each subcommand, in the order of ``ftws --help``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            seen = {}
            for name, sub in action.choices.items():
                seen.setdefault(id(sub), (name, [], sub))[1].append(name)
            for name, names, sub in seen.values():
                yield name, names[1:], sub


def cli_reference(parser: argparse.ArgumentParser) -> str:
    out = [
        "```text",
        parser.format_usage().strip(),
        "```",
        "",
        _escape(parser.description or ""),
        "",
        _options_table(parser),
        "",
        "```text",
        (parser.epilog or "").strip(),
        "```",
    ]
    for name, aliases, sub in _subcommands(parser):
        out += ["", f"## `ftws {name}`", ""]
        if aliases:
            out += ["Also answers to " + ", ".join(f"`ftws {a}`" for a in aliases) + ".", ""]
        description = _escape(sub.description or "")
        out += ["```text", sub.format_usage().strip(), "```", "", description, "", _options_table(sub), ""]
    return "\n".join(out)


# ---------------------------------------------------------- completeness
def check_api(markdown: str) -> None:
    documented = set(re.findall(r"^::: ftws\.(\w+)", markdown, flags=re.MULTILINE))
    missing = sorted(set(ftws.__all__) - documented - {"__version__"})
    if missing:
        log.warning("api.md does not document these names of ftws.__all__: %s", ", ".join(missing))


def check_readme_commands() -> None:
    readme = (ROOT / "README.md").read_text()
    missing = [name for name, _, _ in _subcommands(build_parser()) if f"`ftws {name}" not in readme]
    if missing:
        log.warning("README.md's command table lacks: %s", ", ".join(missing))
