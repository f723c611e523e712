"""Pages of the pvf_gym site written from the code at build time, so they cannot drift.

* ``_generated/environment_spec.md``: the class docstring of
  :class:`pvf_gym.envs.cupboard.CupboardEnv`, a Markdown spec in the style of Gymnasium's
  MuJoCo envs, with its headings moved one level down to sit inside the environment page.
* ``_generated/cli.md``: every ``pvf`` command's ``--help``, walked from
  :func:`pvf_gym.cli.build_parser` (the parser the console script runs).

The API reference renders docstrings as reStructuredText; the env's class docstring is
Markdown, so there it is replaced by a pointer to the environment page, which renders it.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

# Third-party and standard-library types in the signatures and docstrings: without
# intersphinx (the build stays offline and fast) these cannot resolve, and only these are
# ignored by the nitpicky API pages. Every pvf_gym and agents name must resolve.
THIRD_PARTY = (
    "numpy", "np", "numba", "mujoco", "gymnasium", "gym", "scipy", "sklearn", "torch",
    "stable_baselines3", "ray", "matplotlib", "statsmodels", "tqdm", "dtaidistance",
    "collections", "typing", "types", "pathlib", "os", "argparse", "concurrent",
    "multiprocessing", "subprocess", "threading", "io", "inspect",
)
# The same types where a signature names them unqualified, as imported, and the modules'
# own names for numpy.typing.NDArray[...] (type aliases, which autodoc shows by name).
THIRD_PARTY_BARE = (
    "NDArray", "Path", "AutoresetMode", "FloatArray", "IntArray", "BoolArray", "ArrayLike",
)
NITPICK_IGNORE_REGEX: list[tuple[str, str]] = [] if os.environ.get("PVF_DOCS_NO_IGNORE") else [
    (r"py:.*", r"({})\..+".format("|".join(re.escape(m) for m in THIRD_PARTY))),
    (r"py:.*", r"({})".format("|".join(re.escape(n) for n in THIRD_PARTY_BARE))),
]
ENV_CLASS = "pvf_gym.envs.cupboard.CupboardEnv"

# The packages of the API reference, one page each, every public module found at build time,
# so modules added later appear without editing the site. The CLI has its own page.
API_PACKAGES = (
    "pvf_gym", "pvf_gym.assist", "pvf_gym.control", "pvf_gym.guides", "pvf_gym.scene", "pvf_gym.envs",
    "pvf_gym.benchmark", "pvf_gym.stability", "pvf_gym.cli", "agents",
)


def environment_spec() -> str:
    """The env's class docstring as Markdown, headings shifted from ``##`` to ``###``."""
    from pvf_gym.envs.cupboard import CupboardEnv

    doc = inspect.getdoc(CupboardEnv) or ""
    return re.sub(r"^(#+) ", lambda m: "#" + m.group(1) + " ", doc, flags=re.MULTILINE) + "\n"


def version_history() -> str:
    """The "Version History" section of the env's class docstring (the changelog page)."""
    spec = environment_spec()
    return spec.split("### Version History\n", 1)[1].split("\n### ", 1)[0].strip() + "\n"


def _subcommands(parser: argparse.ArgumentParser) -> list[tuple[str, argparse.ArgumentParser]]:
    """(full command, parser) for ``parser`` and every subcommand below it, depth first."""
    found = [(parser.prog, parser)]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                found += _subcommands(sub)
    return found


def cli_reference() -> str:
    """One section per ``pvf`` command: its description and its ``--help`` verbatim."""
    from pvf_gym.cli import build_parser

    lines = [
        "# CLI reference",
        "",
        "Written at build time from the parsers the `pvf` console script runs, so every",
        "command, flag and default here is the installed one. `pvf COMMAND --help` prints the",
        "same text.",
        "",
    ]
    for prog, parser in _subcommands(build_parser()):
        parser.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=88)
        lines += [f"## `{prog}`", "", "```text", parser.format_help().rstrip(), "```", ""]
    return "\n".join(lines)


def api_modules(package: str) -> list[str]:
    """The public modules directly inside ``package`` (not subpackages, not ``_private``)."""
    pkg = importlib.import_module(package)
    return sorted(
        f"{package}.{info.name}"
        for info in pkgutil.iter_modules(pkg.__path__)
        if not info.ispkg and not info.name.startswith("_")
    )


def package_members(package: str) -> list[str]:
    """The public functions and classes that ``package``'s ``__init__`` itself defines."""
    pkg = importlib.import_module(package)
    return sorted(
        name for name, obj in vars(pkg).items()
        if not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
        and getattr(obj, "__module__", None) == package
    )


def api_page(package: str) -> str:
    """reST for one package: its docstring, then each module's docstring and members."""
    lines = [package, "=" * len(package), "", f".. automodule:: {package}"]
    # Functions and classes defined in the package's own __init__ (pvf_gym.assist.resolve, ...),
    # not those it re-exports from its modules, which their modules' sections document.
    own = package_members(package)
    lines += [f"   :members: {', '.join(own)}", ""] if own else [""]
    for module in api_modules(package):
        lines += [module, "-" * len(module), "", f".. automodule:: {module}",
                  "   :members:", "   :ignore-module-all:", ""]
    return "\n".join(lines)


def _write_if_changed(path: Path, text: str) -> None:
    """Write ``text`` only when it differs, so Sphinx does not rebuild unchanged pages."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def write_generated(app: Sphinx) -> None:
    """Write the generated pages into ``docs/_generated`` before Sphinx reads sources."""
    out = Path(app.srcdir) / "_generated"
    _write_if_changed(out / "environment_spec.md", environment_spec())
    _write_if_changed(out / "cli.md", cli_reference())
    _write_if_changed(out / "version_history.md", version_history())
    api = Path(app.srcdir) / "api" / "generated"
    for package in API_PACKAGES:
        _write_if_changed(api / f"{package}.rst", api_page(package))


def markdown_docstring_pointer(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    """Replace the env's Markdown class docstring by a pointer to the page that renders it."""
    if what == "class" and name == ENV_CLASS:
        lines[:] = [
            "The Gymnasium env ``pvf_gym/Cupboard-v0``. Its class docstring is a Markdown",
            "specification (spaces, rewards, info, every keyword argument with its default),",
            "rendered in full on :doc:`/environment`.",
        ]


def _runtime_target(name: str) -> str | None:
    """Where the object importable as ``name`` is defined (``module.qualname``), if anywhere."""
    parts = name.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if isinstance(module, str) and isinstance(qualname, str):
            return f"{module}.{qualname}"
        return None
    return None


def resolve_reexport(app: Sphinx, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve a name a package re-exports (``agents.make_population``) to its definition.

    The API pages document each object once, in the module that defines it; the packages'
    docstrings and the user guide name objects as users import them. A name documented
    nowhere stays unresolved, so the nitpicky build still reports it.
    """
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    target, module, klass = node["reftarget"], node.get("py:module"), node.get("py:class")
    candidates = [target]
    if module:
        candidates += [f"{module}.{klass}.{target}" if klass else "", f"{module}.{target}"]
    for candidate in filter(None, candidates):
        real = _runtime_target(candidate)
        if real is None and module and "." not in target and node["reftype"] in ("data", "const"):
            # Data has no __module__: find the one documented object of that name in the
            # package the reference was written in.
            package = module.split(".")[0]
            hits = [k for k in domain.objects if k.endswith(f".{target}") and k.startswith(package)]
            real = hits[0] if len(hits) == 1 else None
        if real and real != candidate and real in domain.objects:
            return domain.resolve_xref(
                env, node["refdoc"], app.builder, node["reftype"], real, node, contnode
            )
    return None


def results_registry(srcdir: Path) -> dict[str, tuple[str, ...]]:
    """Result name → command, from ``scripts/results.py`` (the one list of results)."""
    spec = importlib.util.spec_from_file_location(
        "pvf_results", srcdir.parent / "scripts" / "results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up by name
    spec.loader.exec_module(module)
    return {r.name: r.command for r in module.RESULTS}


class ResultDirective(SphinxDirective):
    """``{result} NAME``: the fragment ``scripts/results.py NAME`` last wrote.

    A result not generated yet renders as one line naming the command that generates it,
    so a page can list a result before anyone has run it; a name that
    ``scripts/results.py`` does not know is an error.
    """

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        name = self.arguments[0]
        srcdir = Path(self.env.srcdir)
        registry = results_registry(srcdir)
        if name not in registry:
            raise self.error(f"unknown result {name!r}; scripts/results.py knows {sorted(registry)}")
        path = srcdir / "results" / "_fragments" / f"{name}.md"
        self.env.note_dependency(str(path))
        if path.exists():
            text = path.read_text(encoding="utf-8")
        else:
            text = (f"Not generated yet: `python scripts/results.py {name}` runs "
                    f"`{' '.join(registry[name])}` and writes it here.")
        container = nodes.container(classes=["pvf-result"])
        self.state.nested_parse(StringList(text.splitlines(), source=str(path)),
                                self.content_offset, container)
        return [container]


def _attribute_as_prose(self: Any) -> list[str]:
    """An attribute's docstring kept as written (replaces napoleon's inline-type parsing).

    Napoleon reads ``"Physics steps per operator step: 10 at 500 Hz."`` as the type
    ``Physics steps per operator step``, which the nitpicky build then cannot resolve;
    this codebase annotates types in code and writes prose in docstrings.
    """
    return list(self._consume_to_end())


def _alias_aware(original: Any) -> Any:
    """``stringify_annotation`` that writes an ``autodoc_type_aliases`` name as that name.

    Sphinx 9 evaluates the aliases to ``TypeAliasForwardRef`` objects, which its own
    ``stringify_annotation`` does not know: with ``autodoc_typehints = "description"`` the
    API pages then showed ``TypeAliasForwardRef('FloatArray')`` (and, without the aliases,
    ``ndarray[tuple[Any, ...], dtype[float64]]``). Unions and generics recurse through the
    module's own name, so the patched function handles ``FloatArray | None`` too.
    """
    from sphinx.util.inspect import TypeAliasForwardRef

    def stringify(annotation: Any, /, *args: Any, **kwargs: Any) -> str:
        if isinstance(annotation, TypeAliasForwardRef):
            return str(annotation.name)
        return str(original(annotation, *args, **kwargs))

    return stringify


def setup(app: Sphinx) -> dict[str, Any]:
    """Register the generators and the nitpick exceptions."""
    import sphinx.util.typing
    from sphinx.ext.autodoc._dynamic import _type_annotations
    from sphinx.ext.napoleon.docstring import GoogleDocstring

    GoogleDocstring._parse_attribute_docstring = _attribute_as_prose  # type: ignore[method-assign]
    aware = _alias_aware(sphinx.util.typing.stringify_annotation)
    sphinx.util.typing.stringify_annotation = aware
    _type_annotations.stringify_annotation = aware
    app.connect("builder-inited", write_generated)
    app.connect("autodoc-process-docstring", markdown_docstring_pointer)
    app.connect("missing-reference", resolve_reexport)
    app.add_directive("result", ResultDirective)
    app.config.nitpicky = True
    app.config.nitpick_ignore_regex = NITPICK_IGNORE_REGEX
    return {"parallel_read_safe": True, "parallel_write_safe": True}
