"""The shipped type stubs (_core.pyi) match the compiled module.

Names, parameter names, order, kinds (positional / keyword-only), defaults and
return types of every function, and the members of every class, are compared
with the runtime module and pybind11's docstring signatures.
"""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

import magcal
from magcal import _core, _fit

PACKAGE = Path(magcal.__file__).parent
STUB = ast.parse((PACKAGE / "_core.pyi").read_text())


def normalise(annotation: str) -> str:
    """Comparable spelling of a type: no module prefixes, no Annotated shape."""
    a = annotation.replace(" ", "")
    m = re.fullmatch(r"typing\.Annotated\[(.*),\"\[[0-9, ]*\]\"\]", a) or re.fullmatch(
        r"typing\.Annotated\[(.*),\"\[[0-9,]*\]\"\]", a
    )
    if m:
        a = m.group(1)
    for prefix in ("numpy.typing.", "npt.", "numpy.", "np.", "typing.", "magcal._core.", "builtins."):
        a = a.replace(prefix, "")
    return {"Tuple": "tuple", "List": "list"}.get(a, a).replace("Tuple[", "tuple[").replace("List[", "list[")


def stub_functions(body):
    return {n.name: n for n in body if isinstance(n, ast.FunctionDef)}


def stub_classes():
    return {n.name: n for n in STUB.body if isinstance(n, ast.ClassDef)}


def stub_variables(body):
    return {n.target.id: n for n in body if isinstance(n, ast.AnnAssign)}


def runtime_signature(func, name):
    """pybind11's first docstring line `name(args) -> ret` as an ast.FunctionDef."""
    first = func.__doc__.strip().splitlines()[0]
    assert first.startswith(name + "("), first
    return ast.parse(f"def {first}: ...").body[0]


def params(fn: ast.FunctionDef, drop_self: bool):
    a = fn.args
    pos = [p.arg for p in a.posonlyargs + a.args]
    if drop_self and pos and pos[0] == "self":
        pos = pos[1:]
    defaults = [ast.literal_eval(d) if d is not None else None for d in a.defaults]
    kw = [p.arg for p in a.kwonlyargs]
    kw_defaults = [ast.literal_eval(d) if d is not None else "<required>" for d in a.kw_defaults]
    return pos, defaults, kw, kw_defaults


def public(names):
    return {n for n in names if not (n.startswith("__") and n.endswith("__"))}


def test_module_members_match():
    runtime = public(n for n in dir(_core))
    stub = set(stub_functions(STUB.body)) | set(stub_classes()) | public(stub_variables(STUB.body))
    stub |= {a.asname or a.name for n in STUB.body if isinstance(n, ast.ImportFrom) and n.module == "_errors" for a in n.names}
    assert runtime == stub
    assert isinstance(_core.__version__, str) and isinstance(_core.openmp, bool)


@pytest.mark.parametrize("name", sorted(stub_functions(STUB.body)))
def test_function_signatures_match(name):
    stub = stub_functions(STUB.body)[name]
    rt = runtime_signature(getattr(_core, name), name)
    assert params(stub, False) == params(rt, False)
    assert normalise(ast.unparse(stub.returns)) == normalise(ast.unparse(rt.returns))


def _is_enum(cls) -> bool:
    return hasattr(cls, "__members__")


@pytest.mark.parametrize("cls", sorted(stub_classes()))
def test_class_members_match(cls):
    node = stub_classes()[cls]
    runtime_cls = getattr(_core, cls)
    runtime = {n for n in vars(runtime_cls) if not n.startswith("_")}
    fields = stub_variables(node.body)
    methods = stub_functions(node.body)
    if _is_enum(runtime_cls):
        # enumerators: `name: ClassVar[Enum]`, exactly the C++ enumerators
        values = {n for n, a in fields.items() if ast.unparse(a.annotation).startswith("ClassVar")}
        assert values == set(runtime_cls.__members__), cls
        fields = {n: a for n, a in fields.items() if n not in values}
        runtime -= values
        assert {"parse", "names"} <= set(methods), cls
    assert (set(fields) | set(methods)) - {"__init__"} == runtime
    assert ("__init__" in methods) == _constructible(runtime_cls)
    for name, ann in fields.items():  # attributes: read-write properties
        prop = vars(runtime_cls)[name]
        assert isinstance(prop, property) and prop.fset is not None, name
        rt = prop.fget.__doc__.strip().split("->")[-1].strip()
        assert normalise(ast.unparse(ann.annotation)) == normalise(rt), name
    for name, fn in methods.items():
        member = vars(runtime_cls)[name]
        is_prop = any(isinstance(d, ast.Name) and d.id == "property" for d in fn.decorator_list)
        is_static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)
        if _is_enum(runtime_cls) and name in ("__init__", "name", "value"):
            continue  # pybind11's enum machinery
        if is_prop:
            assert isinstance(member, property) and member.fset is None, f"{name} is read-only"
            rt = member.fget.__doc__.strip().split("->")[-1].strip()
            assert normalise(ast.unparse(fn.returns)) == normalise(rt), name
            continue
        assert isinstance(member, staticmethod) == is_static, name
        rt = runtime_signature(getattr(runtime_cls, name), name)
        assert params(fn, not is_static) == params(rt, not is_static), name
        assert normalise(ast.unparse(fn.returns)) == normalise(ast.unparse(rt.returns)), name


def _constructible(cls) -> bool:
    if _is_enum(cls):
        return True
    try:
        cls()
    except TypeError as e:
        assert "No constructor defined" in str(e)
        return False
    return True


def test_ga_options_are_the_settings_fields():
    # fit()'s options are read from the binding: every GaSettings field is one
    fields = {n for n, v in vars(_core.GaSettings).items() if isinstance(v, property)}
    table = _fit.fit_options()
    assert {n for n, path in table.items() if path[:1] == ("ga",) and len(path) == 2} == fields | {f"ga_{n}" for n in fields}


def test_package_is_typed_and_exports():
    assert (PACKAGE / "py.typed").is_file()
    for name in magcal.__all__:
        assert hasattr(magcal, name), name
    assert magcal.__version__ == _core.__version__
    # the Python layer's public functions are annotated (they carry their own types)
    for fn in (magcal.fit, magcal.plane_lambda, magcal.heading, magcal.Calibration.apply, magcal.Calibration.from_dict):
        sig = inspect.signature(fn)
        assert sig.return_annotation is not inspect.Signature.empty, fn
