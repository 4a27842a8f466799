"""Docstring coverage of the public API (in the manner of python-control's docstring test).

For every public function, class and method of every public module of the three packages
(:data:`PUBLIC_MODULES`, found by walking the packages), the numpydoc docstring is parsed with
:class:`numpydoc.docscrape.FunctionDoc` / :class:`~numpydoc.docscrape.ClassDoc` and

* every parameter of the signature is documented under ``Parameters`` (for a class: of its
  constructor, also accepted under ``Attributes`` for data classes and named tuples), and no
  documented parameter is missing from the signature;
* a function or method that returns a value (an ``return <expr>`` in its source) has a
  ``Returns`` (or ``Yields``) section;
* the main entry points (:data:`NEED_EXAMPLES`) have an ``Examples`` section, and every
  ``Examples`` section of a checked object runs as a doctest (``+ELLIPSIS``,
  ``+NORMALIZE_WHITESPACE``; numbers are printed rounded).

Objects defined in files that are being edited elsewhere, and whose docstrings cannot be fixed
here, are listed in :data:`PENDING` with the reason; each entry must still fail (so the list is
shortened as soon as one is fixed) and must still exist.
"""

from __future__ import annotations

import ast
import dataclasses
import doctest
import importlib
import inspect
import textwrap
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

ROOT = Path(__file__).resolve().parents[1]

#: The three packages; every module in them whose dotted name has no part starting with
#: ``_`` is public, and its ``__all__`` (or, without one, its own public names) is checked.
PACKAGES = ("mrpquad_ctrl", "mrpquad_models", "mrpquad_fmu")


def _public_modules() -> tuple[str, ...]:
    """Every public module of :data:`PACKAGES` (found by walking the packages, so a new
    module is checked without being listed here)."""
    import pkgutil

    names = []
    for pkg in PACKAGES:
        mod = importlib.import_module(pkg)
        names.append(pkg)
        for info in pkgutil.walk_packages(mod.__path__, pkg + "."):
            if not any(part.startswith("_") for part in info.name.split(".")):
                names.append(info.name)
    return tuple(names)


#: Modules whose ``__all__`` (or, without one, whose own public names) is the public API.
PUBLIC_MODULES = _public_modules()

#: Main entry points: they must carry a runnable ``Examples`` section.
NEED_EXAMPLES = (
    "mrpquad_ctrl.hybrid.HybridController",
    "mrpquad_ctrl.law.control_law",
    "mrpquad_ctrl.iosys.controller_iosys",
    "mrpquad_ctrl.iosys.closed_loop_iosys",
    "mrpquad_ctrl.simulate.simulate_sampled",
    "mrpquad_ctrl.simulate.simulate_hybrid",
    "mrpquad_ctrl.flat.reference_from_flat",
    "mrpquad_ctrl.params.ControllerParams.for_vehicle",
    "mrpquad_ctrl.analysis.hover.analyze_hover",
    "mrpquad_ctrl.cosim.master.cosimulate",
    "mrpquad_fmu.build.build_controller_fmu",
)

#: Objects that fail the check and live in files owned by other work in progress (their
#: docstrings are not edited from here). Each must still fail; remove an entry once fixed.
PENDING = {
    "mrpquad_ctrl.law.law_kernel_batch": "law.py is edited by the kernel work",
    # the FMU builders: the FMI glue of the plant and native controller FMUs is being
    # unified by other work (models/fmu_build.py, models/realistic_fmu_build.py,
    # fmu_export/native/)
    "mrpquad_fmu.native.build.native_guid": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.fmi3.Var3": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.fmi3.fmi3_model_description": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.fmi3.fmi3_token": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.fmi3.fmi3_variables": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.generate.generated_sources": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.generate.guid_of": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.generate.main": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.generate.normalise": "FMU builder under the FMI glue work",
    "mrpquad_fmu.native.generate.render_sources": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.build_cli": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.fmi2_header_dir": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.fmu_variable_name": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.main": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.plant_fmu_guid": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.python_variable_name": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.render_model_description": "FMU builder under the FMI glue work",
    "mrpquad_models.fmu_build.write_fmu_archive": "FMU builder under the FMI glue work",
    "mrpquad_models.realistic_fmu_build.build_realistic_plant_fmu": "FMU builder under the FMI glue work",
    "mrpquad_models.realistic_fmu_build.main": "FMU builder under the FMI glue work",
    "mrpquad_models.realistic_fmu_build.realistic_fmu_guid": "FMU builder under the FMI glue work",
    "mrpquad_models.realistic_fmu_build.render_realistic_model_description": "FMU builder under the FMI glue work",
}

#: Examples sections that fail as doctests, in files not edited from here (same rules).
PENDING_EXAMPLES = {
}


def _own_public(mod) -> list[str]:
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, v in vars(mod).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == mod.__name__]
    return list(names)


def _qualname(obj) -> str:
    return f"{obj.__module__}.{obj.__qualname__}"


def _collect() -> dict[str, object]:
    """Qualified name -> object, for every public function, class and method."""
    found: dict[str, object] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for modname in PUBLIC_MODULES:
            mod = importlib.import_module(modname)
            for name in _own_public(mod):
                obj = getattr(mod, name)
                if inspect.ismodule(obj) or not (inspect.isclass(obj) or callable(obj)):
                    continue
                if not str(getattr(obj, "__module__", "")).startswith(
                        ("mrpquad_ctrl", "mrpquad_models", "mrpquad_fmu")):
                    continue
                if inspect.isclass(obj):
                    found[_qualname(obj)] = obj
                    for mname, member in vars(obj).items():
                        if mname.startswith("_"):
                            continue
                        if isinstance(member, (staticmethod, classmethod)):
                            member = getattr(obj, mname)
                        if inspect.isfunction(member) or inspect.ismethod(member):
                            found[f"{_qualname(obj)}.{mname}"] = member
                elif inspect.isfunction(obj) or hasattr(obj, "py_func"):
                    func = getattr(obj, "py_func", obj)
                    found[_qualname(func)] = func
    return found


OBJECTS = _collect()


def _returns_value(func) -> bool:
    try:
        src = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False
    tree = ast.parse(src)
    fn = tree.body[0]
    if isinstance(fn, ast.ClassDef):
        return False
    stack, returns, yields = list(fn.body), False, False
    while stack:  # the function's own body, not nested functions or classes
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            returns = True
        if isinstance(node, (ast.Yield, ast.YieldFrom)):
            yields = True
        stack.extend(ast.iter_child_nodes(node))
    return returns or yields


def _signature_params(obj) -> list[str] | None:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls"):
            continue
        if p.kind is p.VAR_POSITIONAL:
            out.append(f"*{p.name}")
        elif p.kind is p.VAR_KEYWORD:
            out.append(f"**{p.name}")
        else:
            out.append(p.name)
    return out


def _documented(section) -> list[str]:
    names = []
    for item in section:
        for n in item.name.split(","):
            n = n.strip()
            if n:
                names.append(n.replace("\\*", "*"))
    return names


def problems(qualname: str, obj) -> list[str]:
    """What is wrong with the docstring of ``obj`` (empty when nothing is)."""
    doc = inspect.getdoc(obj) if not inspect.isclass(obj) else obj.__doc__
    if not doc or not doc.strip():
        return ["no docstring"]
    if dataclasses.is_dataclass(obj) and doc.startswith(f"{obj.__name__}("):
        return ["no docstring (only the generated dataclass signature)"]
    out: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpydoc warns about unknown or malformed sections
        try:
            parsed = ClassDoc(obj, doc=doc) if inspect.isclass(obj) else FunctionDoc(obj, doc=doc)
        except Exception as exc:  # noqa: BLE001 -- any parse failure is a finding
            return [f"numpydoc cannot parse it: {exc}"]
    params = _documented(parsed["Parameters"]) + _documented(parsed["Other Parameters"])
    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            sig = []
        else:
            sig = _signature_params(obj) or []
            if dataclasses.is_dataclass(obj) or hasattr(obj, "_fields"):
                params = params + _documented(parsed["Attributes"])
                for base in obj.__mro__[1:]:  # fields inherited from a documented dataclass
                    if dataclasses.is_dataclass(base) and base.__doc__:
                        params += _documented(ClassDoc(base, doc=base.__doc__)["Attributes"])
    else:
        sig = _signature_params(obj) or []
    sig_plain = [s.lstrip("*") for s in sig]
    for name in sig:
        if name not in params and name.lstrip("*") not in params:
            out.append(f"parameter {name!r} not documented")
    for name in _documented(parsed["Parameters"]):
        if name.lstrip("*") not in sig_plain:
            out.append(f"documented parameter {name!r} not in the signature")
    if not inspect.isclass(obj) and _returns_value(obj) and not (
            parsed["Returns"] or parsed["Yields"]):
        out.append("returns a value but has no Returns section")
    if qualname in NEED_EXAMPLES and not parsed["Examples"]:
        out.append("no Examples section")
    return out


def test_public_objects_found():
    assert len(OBJECTS) > 100
    for name in NEED_EXAMPLES:
        assert name in OBJECTS, name


@pytest.mark.parametrize("qualname", sorted(OBJECTS))
def test_docstring(qualname):
    found = problems(qualname, OBJECTS[qualname])
    if qualname in PENDING:
        assert found, f"{qualname} passes now: remove it from PENDING"
        return
    assert not found, f"{qualname}: {found}"


def test_pending_entries_exist():
    assert not set(PENDING) - set(OBJECTS), set(PENDING) - set(OBJECTS)


def _with_examples() -> list:
    out = []
    for qualname, obj in sorted(OBJECTS.items()):
        doc = inspect.getdoc(obj)
        if doc and "Examples\n--------" in doc and ">>>" in doc:
            out.append(pytest.param(qualname, id=qualname))
    return out


@pytest.mark.parametrize("qualname", _with_examples())
def test_examples_run(qualname, tmp_path, monkeypatch):
    """The ``Examples`` sections are doctests; they run in a scratch folder."""
    monkeypatch.chdir(tmp_path)
    obj = OBJECTS[qualname]
    doc = inspect.getdoc(obj)
    examples = doc[doc.index("Examples\n--------"):]
    globs = dict(vars(importlib.import_module(obj.__module__)))  # as doctest.testmod does
    test = doctest.DocTestParser().get_doctest(examples, globs, qualname, None, 0)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    result = runner.summarize(verbose=False)
    if qualname in PENDING_EXAMPLES:
        assert result.failed, f"{qualname}: its Examples pass now: remove it from PENDING_EXAMPLES"
        return
    assert result.failed == 0, f"{qualname}: {result.failed} of {result.attempted} examples fail"
