"""The `.pyi` stubs name exactly what the compiled module has."""

import ast
import inspect
import pathlib

import kfc
import kfc._kfc as native

STUB = pathlib.Path(kfc.__file__).with_name("_kfc.pyi")


def stub_names():
    tree = ast.parse(STUB.read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        if isinstance(node, ast.ClassDef):
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
    return {n for n in top if not n.startswith("_") or n == "__version__"}, members


def public(names):
    return {n for n in names if not n.startswith("_") or n == "__version__"}


def test_stub_top_level_names_match_the_module():
    top, _ = stub_names()
    module = public(n for n in dir(native) if not inspect.ismodule(getattr(native, n)))
    assert top == module


def test_stub_class_members_match_the_classes():
    _, members = stub_names()
    for cls_name, names in members.items():
        cls = getattr(native, cls_name)
        if issubclass(cls, BaseException):
            continue
        own = {n for n in dir(cls) if not n.startswith("_") and n not in dir(object)}
        base_own = set()
        for base in cls.__mro__[1:]:
            if base is not object:
                base_own |= {n for n in dir(base) if not n.startswith("_")}
        expected = own - base_own if cls_name != "Controller" else own
        assert public(names) == expected, cls_name


def test_package_exports_the_module():
    assert set(kfc.__all__) == public(n for n in dir(native) if not inspect.ismodule(getattr(native, n)))
