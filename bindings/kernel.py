"""Load a built kernel: NumPy in and out, methods named exactly like the C functions.

Each method takes one state (arrays of shape ``(nq,)``) or a batch (shape
``(N, nq)``, evaluated in one C call) and returns new arrays: vectors
``(nq,)`` / ``(N, nq)``, matrices ``(nq, nq)`` / ``(N, nq, nq)`` (row-major).
"""
from __future__ import annotations

import importlib.util
import inspect
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ctcgen.bindings.build import find_extension, module_name
from ctcgen.bindings.output import read_stamp
from ctcgen.codegen.emit import MANIFEST_FORMAT_VERSION
from ctcgen.codegen.functions import TABLE, Arg, KernelFunction, roots, structs_first
from ctcgen.control.gains import Gains
from ctcgen.core.errors import CtcgenError, UsageError

from .bound import Binding
from .calls import KernelError
from .loops import Loops
from .params import RuntimeParams


class Kernel(RuntimeParams, Binding, Loops):
    """A compiled robot kernel; see the generated header for each function's equation.

    Composed of the calls' plumbing (:class:`~ctcgen.bindings.calls.KernelBase`), the
    run-time parameters (:class:`~ctcgen.bindings.params.RuntimeParams`), :meth:`bind`
    (:class:`~ctcgen.bindings.bound.Binding`) and the C loops
    (:class:`~ctcgen.bindings.loops.Loops`); the array methods are made from the table."""

    def __init__(self, out_dir: Path, manifest: dict[str, Any], module: Any):
        super().__init__(out_dir, manifest, module)
        self._init_params()

    def __repr__(self) -> str:
        return (f"<ctcgen Kernel {self.name!r}: nq={self.nq}, {self.manifest['real']}, "
                f"{self.out_dir}>")

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled as its folder (absolute) and the hash of the sources it was built from
        (and :attr:`params`, with run-time parameters); unpickling loads that folder
        again, e.g. in a process pool started with spawn."""
        params = None if self._p_view is None else self._p_view.tolist()
        return (_reload, (str(Path(self.out_dir).resolve()), self.manifest["sources_sha256"],
                          params))

    # ------------------------------------------------------------------ the C API

    # The array functions of the C API (inverse_dynamics, mass_matrix, ...,
    # computed_torque) are methods made from ctcgen.codegen.functions.TABLE below the class.

    def gains_from_settling_time(self, t_s: Any) -> Gains:
        """kp = w0^2, kv = 2 w0 with w0 = P / t_s; ``t_s`` a scalar or shape (nq,)."""
        t = np.broadcast_to(np.asarray(t_s, dtype=self.dtype), (self.nq,))
        t = np.ascontiguousarray(t)
        g = self._ffi.new(f"{self.name}_gains_t *")
        rc = getattr(self._lib, f"{self.name}_gains_from_settling_time")(
            self._ffi.from_buffer(f"{self._ctype}[]", t), g)
        if rc != 0:
            raise KernelError("gains_from_settling_time", rc)
        return self._unpack(g)

    def default_gains(self) -> Gains:
        """Gains for the description's settling times."""
        g = self._ffi.new(f"{self.name}_gains_t *")
        rc = getattr(self._lib, f"{self.name}_default_gains")(g)
        if rc != 0:
            raise KernelError("default_gains", rc)
        return self._unpack(g)

    def _unpack(self, g: Any) -> Gains:
        kp = np.array([g.kp[i] for i in range(self.nq)], dtype=self.dtype)
        kv = np.array([g.kv[i] for i in range(self.nq)], dtype=self.dtype)
        kp.setflags(write=False)  # the struct below must stay in step with them
        kv.setflags(write=False)
        return Gains(kp=kp, kv=kv, struct=g)

def _array_method(spec: KernelFunction) -> Any:
    """The :class:`Kernel` method of an array function of the table: NumPy arrays in,
    one new array out; one state through the no-copy fast path, anything else (other
    dtypes, lists, batches) through :meth:`Kernel._call`."""
    fname, outputs = spec.name, spec.outputs
    single = len(outputs) == 1
    structs = [a.shape for a in structs_first(spec)]  # gains, robust constants: first
    n_structs = len(structs)
    names = [a.python_name for a in spec.inputs[n_structs:]]
    arity = len(spec.inputs)
    params = [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)] + [
        inspect.Parameter(a.python_name, inspect.Parameter.POSITIONAL_OR_KEYWORD)
        for a in spec.inputs]
    signature = inspect.Signature(params, return_annotation=np.ndarray if single else tuple)

    def result(outs: list[np.ndarray]) -> Any:
        return outs[0] if single else tuple(outs)

    def method(self: Kernel, *args: Any, **kwargs: Any) -> Any:
        if kwargs or len(args) != arity:
            args = signature.bind(self, *args, **kwargs).args[1:]
        shapes = self._shapes[fname]
        named = dict(zip([o.name for o in outputs], shapes))
        if not n_structs:
            found = self._fast(fname, args, shapes)
            return result(found if found is not None else
                          self._call(fname, dict(zip(names, args)), named))
        c_structs = tuple(self._struct(shape, x) for shape, x in zip(structs, args[:n_structs]))
        arrays = args[n_structs:]
        found = self._fast(fname, arrays, shapes, structs=c_structs)
        if found is not None:
            return result(found)
        return result(self._call(fname, dict(zip(names, arrays)), named, structs=c_structs))

    def shape_text(out: Arg) -> str:
        dims = ", ".join(out.dims)
        return f"{out.name} of shape ({dims}{',' if len(out.dims) == 1 else ''})"

    what = shape_text(outputs[0]) if single else \
        "a tuple (" + ", ".join(shape_text(o) for o in outputs) + ")"
    doc = [spec.summary, *spec.details, "",
           f"Inputs of shape (nq,), or all (N, nq) for a batch; returns {what}, each with a "
           f"leading N for a batch. Same as the C function NAME_{fname}."]
    method.__name__ = method.__qualname__ = fname
    method.__qualname__ = f"Kernel.{fname}"
    method.__doc__ = "\n".join(doc)
    method.__signature__ = signature  # type: ignore[attr-defined]
    return method


for _spec in TABLE:
    if _spec.python == "array":
        setattr(Kernel, _spec.name, _array_method(_spec))
    elif not callable(getattr(Kernel, _spec.name, None)):
        raise RuntimeError(f"Kernel has no method for {_spec.name} (python='custom')")
del _spec


class NotBuiltError(CtcgenError, AttributeError):
    """A function the build left out (``build --functions``): an AttributeError (so
    ``hasattr`` says False) and, on the command line, a usage error (exit 2)."""

    exit_code = 2


class _NotBuilt:
    """A :class:`Kernel` method of a function the build left out (``build --functions``):
    reading it raises :class:`NotBuiltError`, one line that says how to rebuild with it."""

    def __init__(self, name: str, built: tuple[str, ...]):
        self.name, self.built = name, built

    def __get__(self, obj: Any, owner: Any = None) -> Any:
        raise NotBuiltError(f"{self.name}: not built: rebuild with --functions "
                            f"{','.join((*self.built, self.name))}")


def require_built(kernel: Kernel, wanted: Iterable[str], command: str, purpose: str) -> None:
    """Raise :class:`UsageError` unless ``kernel``'s build holds every function of
    ``wanted``, which ``purpose`` (e.g. "the robust law's run", "tuning") calls: one line,
    prefixed by ``command``, naming every function it lacks at once and the ``--functions``
    that builds them too (a build of some functions, ``build --functions``)."""
    built = [f["name"] for f in kernel.manifest["functions"]]
    lacking = [n for n in dict.fromkeys(wanted) if n not in built]
    if not lacking:
        return
    chosen = (kernel.manifest.get("options") or {}).get("functions") or built
    raise UsageError(f"{command}: {kernel.out_dir} has no {' and no '.join(lacking)} (built "
                     f"with --functions {','.join(roots(chosen))}); {purpose} needs "
                     f"{'them' if len(lacking) > 1 else 'it'}: rebuild with --functions "
                     f"{','.join(roots([*chosen, *lacking]))}")


def _kernel_class(manifest: dict[str, Any]) -> type[Kernel]:
    """:class:`Kernel`, or for a build of some functions (``build --functions``, the
    manifest's "options"/"functions") a subclass whose methods of the functions left out
    raise AttributeError (:class:`_NotBuilt`)."""
    chosen = (manifest.get("options") or {}).get("functions")
    if chosen is None:
        return Kernel
    built = {f["name"] for f in manifest["functions"]}
    return type("Kernel", (Kernel,), {
        "__module__": Kernel.__module__, "__qualname__": Kernel.__qualname__,
        **{spec.name: _NotBuilt(spec.name, roots(chosen)) for spec in TABLE
           if spec.name not in built}})


def _reload(out_dir: str, sources_sha256: str, params: list[float] | None = None) -> Kernel:
    """Unpickle a :class:`Kernel`: load its folder, which must still hold that build
    (and set its run-time parameters, if it had them)."""
    kernel = load_kernel(out_dir)
    if kernel.manifest["sources_sha256"] != sources_sha256:
        raise RuntimeError(f"{out_dir}: rebuilt since this kernel was pickled (sources "
                           f"{sources_sha256[:12]}, now {kernel.manifest['sources_sha256'][:12]}); "
                           f"load it again with ctcgen.load({out_dir!r})")
    if params is not None:
        kernel.params = params
    return kernel


#: The manifest layout this version of ctcgen reads: ``format_version``'s MAJOR in
#: manifest.json (a MINOR only adds keys).
MANIFEST_MAJOR = MANIFEST_FORMAT_VERSION[0]


def _format_major(manifest: dict[str, Any]) -> int | None:
    """The MAJOR of a manifest's ``format_version``; None if it has none (an older build)."""
    version = manifest.get("format_version")
    major = version.get("major") if isinstance(version, dict) else None
    return major if isinstance(major, int) else None


class StaleBuildError(CtcgenError, RuntimeError):
    """The folder holds a build that this version of ctcgen cannot load."""

    exit_code = 2


def _rebuild_hint(out_dir: Path, manifest: dict[str, Any]) -> str:
    paths = (read_stamp(out_dir) or {}).get("paths")  # this machine's path, if it built it
    source = paths.get("source") if isinstance(paths, dict) else None
    if not isinstance(source, str):
        source = manifest.get("source") if isinstance(manifest.get("source"), str) else None
    return f"rebuild with `ctcgen build {source or 'ROBOT.yaml'} -o {out_dir} --force`"


def load_kernel(out_dir: str | Path) -> Kernel:
    """Load the kernel built in ``out_dir`` (a folder written by ``ctcgen build``).

    Raises
    ------
    FileNotFoundError
        If the folder has no manifest or no compiled extension (build it first).
    StaleBuildError
        If the folder was built by another version of ctcgen, or its manifest or
        extension cannot be read (the message says how to rebuild it).
    """
    from ctcgen import __version__

    out_dir = Path(out_dir)
    try:
        manifest = json.loads((out_dir / "manifest.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{out_dir}: no manifest.json; run `ctcgen build` first") from None
    except (OSError, ValueError) as exc:
        raise StaleBuildError(f"{out_dir}/manifest.json cannot be read ({exc}); "
                              f"{_rebuild_hint(out_dir, {})}") from None
    if not isinstance(manifest, dict):
        raise StaleBuildError(f"{out_dir}/manifest.json is not a ctcgen manifest; "
                              f"{_rebuild_hint(out_dir, {})}")
    built_by = (manifest.get("versions") or {}).get("ctcgen") \
        if isinstance(manifest.get("versions"), dict) else None
    major = _format_major(manifest)
    if major != MANIFEST_MAJOR or built_by != __version__:
        raise StaleBuildError(
            f"{out_dir}: built by ctcgen {built_by or '(unknown version)'} (manifest format "
            f"{major if major is not None else '(none)'}), which ctcgen {__version__} cannot "
            "load; "
            f"{_rebuild_hint(out_dir, manifest)}")
    path = find_extension(out_dir, manifest)
    if path is None:
        raise FileNotFoundError(
            f"{out_dir}: no compiled extension {module_name(manifest)}*; run `ctcgen build "
            f"{manifest.get('source', 'ROBOT.yaml')} -o {out_dir}` to compile it")
    spec = importlib.util.spec_from_file_location(module_name(manifest), path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
        return _kernel_class(manifest)(out_dir, manifest, module)
    except (ImportError, AttributeError, KeyError, TypeError) as exc:  # damaged or mismatched
        raise StaleBuildError(f"{path}: cannot be loaded ({type(exc).__name__}: "
                              f"{str(exc).splitlines()[0] if str(exc) else ''}); "
                              f"{_rebuild_hint(out_dir, manifest)}") from None
