"""xacro -> URDF -> :class:`RobotDescription`, without a ROS installation.

A ``.urdf.xacro`` is expanded in-process by the maintained ``xacro`` package from PyPI
(the extra ``ctcgen[xacro]``), so macros, properties, math, includes, conditionals,
``$(arg)``, ``$(env)`` and ``$(eval)`` mean exactly what they mean to ``ros2 run xacro
xacro``. Three things ROS would provide are provided here instead:

- ``$(find NAME)`` (and ``find('NAME')`` in ``$(eval)``): xacro asks
  ``ament_index_python``; ctcgen answers from ``--package NAME=DIR`` first, then
  ``AMENT_PREFIX_PATH`` (``PREFIX/share/NAME`` of a prefix whose ament index lists
  NAME, or that holds ``share/NAME/package.xml``), then ``ROS_PACKAGE_PATH`` (the
  folder under one of its roots whose ``package.xml`` names NAME, as rospkg finds it);
- ``package://NAME/...`` in an include's ``filename`` or ``xacro.load_yaml``: the same
  lookup (meshes and other ``package://`` URIs of the expansion are visuals, which
  ctcgen does not read, so they are left alone);
- safety: every file xacro includes is checked like the top file (size, UTF-8,
  ``defusedxml``: no DTD or entities) before xacro's minidom parses it.

Errors of the expansion are one line at the xacro file (the included one where the
problem is) and, where the text xacro names can be found in it, its line and column;
the expansion's own problems (a negative mass from a property, ...) are reported at
their line of the expansion, shown as ``FILE (expanded)``, which ``ctcgen build`` keeps
beside the build as ``NAME.expanded.urdf`` (its sha256 in the manifest's options).

xacro evaluates ``${...}`` with Python's ``eval`` in a namespace without builtins
(and refuses names with ``__``): a xacro file is a program, as it is to ROS, so
expand only files you trust. ctcgen's own readers never evaluate text.
"""
from __future__ import annotations

import contextlib
import dataclasses
import difflib
import io
import os
import re
import warnings
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

from ..core.errors import DescriptionError, Problem, UsageError
from .nodes import STDIN_SHOWN, check_xml, read_text
from .robot import RobotDescription

#: ``ReadOptions.extra`` keys of this reader: ``{NAME: VALUE}`` (``--xacro-arg``) and
#: ``{NAME: DIR}`` (``--package``).
ARGS, PACKAGES = "xacro_args", "packages"
#: What to install when the xacro package is missing.
EXTRA = "pip install 'ctcgen[xacro]'"
#: How problems in the expansion name their file.
EXPANDED = "{} (expanded)"


class _UnknownPackage(Exception):
    def __init__(self, name: str):
        super().__init__(name)
        self.name = name


def find_package(name: str, packages: Mapping[str, str]) -> str:
    """The folder of ROS package ``name``: ``packages`` (``--package``), else
    ``AMENT_PREFIX_PATH``'s share folders, else ``ROS_PACKAGE_PATH``'s packages.

    Raises ``_UnknownPackage`` when none has it.
    """
    if name in packages:  # absolute: xacro joins a relative one to the including file's folder
        return os.path.abspath(packages[name])
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        share = Path(prefix) / "share"
        if (share / "ament_index" / "resource_index" / "packages" / name).is_file() or \
                (share / name / "package.xml").is_file():
            return str(share / name)
    for root in filter(None, os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
        found = _ros_package(Path(root), name)
        if found is not None:
            return str(found)
    raise _UnknownPackage(name)


def _ros_package(root: Path, name: str) -> Path | None:
    """The folder under ``root`` whose package.xml names ``name`` (rospkg's crawl: a
    package's own subfolders are not searched, nor folders with CATKIN_IGNORE)."""
    for here, dirs, files in os.walk(root):
        if "CATKIN_IGNORE" in files:
            dirs[:] = []
            continue
        if "package.xml" in files:
            dirs[:] = []
            named = _package_name(Path(here) / "package.xml")
            if named == name or (named is None and Path(here).name == name):
                return Path(here)
        dirs.sort()
    return None


def _package_name(manifest: Path) -> str | None:
    try:
        root = check_xml(manifest.read_text(encoding="utf-8"), str(manifest))
    except (OSError, UnicodeDecodeError, DescriptionError):
        return None
    text = root.findtext("name")
    return text.strip() if text else None


def read_xacro(text: str, shown: str, *, strict: bool = False, mimic: str = "reject",
               name: str | None = None, merge: Callable[..., Any] | None = None,
               extra: Mapping[str, Any] | None = None) -> RobotDescription:
    """The description of the xacro ``text`` (the file ``shown``): expanded
    (:func:`expand`, with ``extra``'s ARGS and PACKAGES), then read by the URDF reader
    (the other options are its own), whose problems point into the expansion;
    ``source`` is the xacro file and ``expanded`` the expansion."""
    from .urdf import urdf_description

    extra = extra or {}
    expanded = expand(text, shown, extra.get(ARGS) or {}, extra.get(PACKAGES) or {})
    where = EXPANDED.format(shown)
    try:
        desc = urdf_description(expanded, where, strict=strict, mimic=mimic, name=name,
                                merge=merge)
    except DescriptionError as exc:
        raise DescriptionError([dataclasses.replace(
            p, fix=(p.fix + " " if p.fix else "") + "(a line of xacro's expansion: ctcgen "
            "expand writes it, a build keeps it as NAME.expanded.urdf; the value comes from "
            f"{shown} or a file it includes)") if p.path == where else p
            for p in exc.problems]) from None
    return dataclasses.replace(desc, source=shown, expanded=expanded)


def expand(text: str, shown: str, args: Mapping[str, str],
           packages: Mapping[str, str], sources: dict[str, str] | None = None) -> str:
    """The URDF that xacro makes of ``text`` (the file ``shown``, or standard input,
    whose includes are then relative to the working folder), with xacro arguments
    ``args`` and packages ``packages`` (NAME -> folder); ``sources``, when given, is
    filled with the text of every file read (by the path shown in messages).

    Raises
    ------
    DescriptionError
        One line at the xacro file (and line, where it can be found) of xacro's error,
        or naming the extra when the xacro package is missing.
    UsageError
        An argument that no file of the expansion declares or uses.
    """
    try:
        import xacro
    except ImportError:
        raise DescriptionError([Problem(shown, 1, 1, "(xacro)",
                                        "this is a xacro file, and expanding it needs the "
                                        "xacro package, which is not installed", EXTRA)]
                               ) from None
    path = None if shown == STDIN_SHOWN else shown
    texts: dict[str | None, str] = {path: text}
    caught = io.StringIO()
    with _patched(xacro, packages, texts), contextlib.redirect_stderr(caught):
        try:
            xacro.init_stacks(path)
            xacro.all_includes = []
            doc = xacro.parse(text)
            xacro.process_doc(doc, mappings=dict(args), verbosity=1)
        except DescriptionError:
            raise  # an included file that is not safe XML, at its line
        except Exception as exc:  # noqa: BLE001 -- xacro raises anything its files cause
            raise _located(exc, xacro, texts, shown, packages) from None
    for line in caught.getvalue().splitlines():
        if line.strip() and not line.startswith(("when ", "in file", "included from",
                                                 "instantiated from")):
            warnings.warn(f"{shown}: xacro: {line.strip()}", stacklevel=2)
    _check_args(args, texts, shown)
    if sources is not None:
        sources.update({_shown(f, shown): body for f, body in texts.items()})
    body = doc.documentElement.toprettyxml(indent="  ")
    name = Path(shown).name
    return (f'<?xml version="1.0"?>\n<!-- Expanded by ctcgen with xacro from {name}: '
            f"do not edit; edit {name} -->\n{body}")


@contextlib.contextmanager
def _patched(xacro: Any, packages: Mapping[str, str],
             texts: dict[str | None, str]) -> Iterator[None]:
    """xacro's package lookup, include paths and file parser replaced by ctcgen's for
    the expansion (and restored after it)."""
    import xml.dom.minidom

    from xacro import substitution_args as sa

    old_find, old_eval_find = sa._eval_find, sa._eval_dict["find"]
    old_parse, old_abs = xacro.parse, xacro.abs_filename_spec

    def lookup(name: str) -> str:
        return find_package(name, packages)

    def abs_filename_spec(spec: str) -> str:
        m = re.match(r"package://([^/]+)/(.*)\Z", spec, re.DOTALL)
        if m:
            return os.path.join(lookup(m.group(1)), m.group(2))
        return str(old_abs(spec))

    def parse(inp: Any, filename: str | None = None) -> Any:
        if inp is not None:
            return xml.dom.minidom.parseString(inp) if isinstance(inp, str) else inp
        full = os.path.join(xacro.root_dir, filename or "")
        if not os.path.isfile(full):
            xacro.filestack.pop()  # as xacro's parse: the include's file is the one at fault
            error = FileNotFoundError(2, "No such file or directory", full)
            raise xacro.XacroException(f"No such file or directory: {full}", exc=error)
        body, where = read_text(full)
        check_xml(body, where)
        texts[filename] = body
        return xml.dom.minidom.parseString(body)

    sa._eval_find, sa._eval_dict["find"] = lookup, lookup
    xacro.parse, xacro.abs_filename_spec = parse, abs_filename_spec
    try:
        yield
    finally:
        sa._eval_find, sa._eval_dict["find"] = old_find, old_eval_find
        xacro.parse, xacro.abs_filename_spec = old_parse, old_abs
        xacro.substitution_args_context["arg"] = {}


def _cause(exc: BaseException) -> BaseException:
    """The innermost exception xacro wrapped."""
    seen = 0
    while getattr(exc, "exc", None) is not None and seen < 20:
        exc = exc.exc  # type: ignore[attr-defined]
        seen += 1
    return exc


def _located(exc: Exception, xacro: Any, texts: Mapping[str | None, str], shown: str,
             packages: Mapping[str, str]) -> DescriptionError:
    """xacro's error as one line at the file it was processing and, where the text it
    names is found there, its line and column."""
    cause = _cause(exc)
    message = " ".join(str(exc).split())
    macros = [m.body.getAttribute("name") for m in (xacro.macrostack or [])]
    files = list(reversed(xacro.filestack or [None]))
    if xacro.macrostack:
        defined = xacro.macrostack[-1].history[-1][-1] if xacro.macrostack[-1].history else None
        files.insert(0, defined)
    needles: list[str] = []
    fix = "see xacro's documentation (wiki.ros.org/xacro)"
    if isinstance(cause, _UnknownPackage):
        message = f"$(find {cause.name}): unknown ROS package {cause.name!r}"
        known = sorted(packages)
        fix = (f"pass --package {cause.name}=DIR (the package's folder), or set "
               "AMENT_PREFIX_PATH or ROS_PACKAGE_PATH" +
               (f" (given: {', '.join(known)})" if known else ""))
        needles = [f"find {cause.name}", f"package://{cause.name}/", f"'{cause.name}'"]
    elif isinstance(cause, FileNotFoundError) or "No such file" in message:
        missing = getattr(cause, "filename", None) or message.rsplit(" ", 1)[-1]
        message = f"xacro:include: no such file {_shown(os.path.normpath(str(missing)), shown)}"
        fix = "check the include's filename (relative to the including file) or the package"
        needles = [Path(str(missing)).name]
    elif type(cause).__name__ == "ArgException":
        name = str(cause)
        message = f"$(arg {name}): undefined xacro argument {name!r}"
        fix = (f"pass --xacro-arg {name}:=VALUE, or declare it with "
               f'<xacro:arg name="{name}" default="..."/>')
        needles = [f"arg {name}", f"arg('{name}')", f'arg("{name}")']
    else:
        m = re.search(r"when evaluating expression '(.*)'\s*\Z", str(exc), re.DOTALL)
        if m:
            needles.append("${" + m.group(1) + "}")
        if "is not defined" in message:
            fix = ('define it (<xacro:property name="..." value="..."/>) or correct the '
                   "name")
        elif "conditional" in message:
            fix = "a condition evaluates to true, false, 1 or 0"
        for pattern in (r"unknown macro name: (xacro:\S+)", r'conditional "(.*?)" evaluated',
                        r'Invalid parameter "(.*?)"', r'Undefined block "(.*?)"',
                        r"name '(.*?)' is not defined"):
            found = re.search(pattern, message)
            if found:
                needles.append(("<" if pattern.startswith("unknown") else "") + found.group(1))
        needles += [f"<xacro:{name}" for name in reversed(macros)]
    if macros:
        message += f" (while instantiating macro {macros[-1]!r})"
    for f in files:
        body = texts.get(f)
        for needle in needles:
            at = body.find(needle) if body is not None else -1
            if at >= 0:
                line = body.count("\n", 0, at) + 1  # type: ignore[union-attr]
                col = at - (body.rfind("\n", 0, at) + 1) + 1  # type: ignore[union-attr]
                return DescriptionError([Problem(_shown(f, shown), line, col, "(xacro)",
                                                 message, fix)])
    return DescriptionError([Problem(_shown(files[0] if files else None, shown), 1, 1,
                                     "(xacro)", message, fix)])


def _shown(path: str | None, top: str) -> str:
    """A file of the expansion as messages show it: relative to the working folder when
    it is inside it (as the description's own path is shown)."""
    if path is None:
        return STDIN_SHOWN if top == STDIN_SHOWN else top
    rel = os.path.relpath(path)
    return rel if not rel.startswith("..") else os.path.abspath(path)


def _check_args(args: Mapping[str, str], texts: Mapping[str | None, str],
                shown: str) -> None:
    """Refuse an argument that no file of the expansion declares or uses (a typo would
    otherwise be ignored silently, as xacro does)."""
    known: set[str] = set()
    for body in texts.values():
        known |= set(re.findall(r"<xacro:arg\s[^>]*?name\s*=\s*[\"']([^\"']+)", body))
        known |= set(re.findall(r"\$\(arg\s+([^\s)]+)\s*\)", body))
        known |= set(re.findall(r"\barg\(\s*[\"']([^\"']+)", body))
    for name in args:
        if name not in known:
            close = difflib.get_close_matches(name, sorted(known), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else \
                (f"; its arguments: {', '.join(sorted(known))}" if known else
                 "; it has no arguments")
            raise UsageError(f"--xacro-arg {name}:={args[name]}: {shown} declares no xacro "
                             f"argument {name!r}{hint}")


__all__ = ["ARGS", "EXPANDED", "PACKAGES", "expand", "find_package", "read_xacro"]
