"""The native module's type stub (`flakelab/_native.pyi`) against the module itself: the same public
names, and for every function and method the same parameters, kinds and defaults."""

import ast
import inspect
import os

import flakelab
from flakelab import _native

STUB = os.path.join(os.path.dirname(flakelab.__file__), "_native.pyi")
if not os.path.exists(STUB):  # the source tree's, where the installed wheel was built from
    STUB = os.path.join(os.path.dirname(__file__), "..", "python", "flakelab", "_native.pyi")


def _stub():
    with open(STUB, encoding="utf-8") as f:
        return ast.parse(f.read())


def _params(fn, method=False):
    """(name, kind, default) of a stub function's parameters (kinds as inspect names them)."""
    a = fn.args
    out = []
    positional = a.posonlyargs + a.args
    defaults = [None] * (len(positional) - len(a.defaults)) + [ast.literal_eval(d) for d in a.defaults]
    for arg, d in zip(positional, defaults):
        out.append((arg.arg, "POSITIONAL_OR_KEYWORD", d))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults):
        out.append((arg.arg, "KEYWORD_ONLY", None if d is None else ast.literal_eval(d)))
    return out[1:] if method else out


def _actual(obj):
    sig = inspect.signature(obj)
    return [(p.name, p.kind.name, None if p.default is inspect.Parameter.empty else p.default) for p in sig.parameters.values()]


def test_every_public_name_is_in_the_stub_and_no_other():
    tree = _stub()
    stub_names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            stub_names.add(node.name)
        elif isinstance(node, ast.AnnAssign):
            stub_names.add(node.target.id)
    module_names = {n for n in dir(_native) if not n.startswith("_")}
    assert module_names - stub_names == set(), "in the module, not in the stub"
    assert stub_names - module_names == set(), "in the stub, not in the module"


def test_every_function_has_the_stubs_parameters():
    checked = 0
    for node in _stub().body:
        if isinstance(node, ast.FunctionDef):
            assert _params(node) == _actual(getattr(_native, node.name)), node.name
            checked += 1
        elif isinstance(node, ast.ClassDef) and node.name == "Preview":
            for m in node.body:
                if not isinstance(m, ast.FunctionDef):
                    continue
                if any(isinstance(d, ast.Name) and d.id == "property" for d in m.decorator_list):
                    assert inspect.isgetsetdescriptor(getattr(_native.Preview, m.name)), m.name
                elif m.name == "__init__":
                    want = [(n, "POSITIONAL_OR_KEYWORD", d) for n, _, d in _params(m, method=True)]
                    assert want == _actual(_native.Preview), "Preview()"
                else:
                    # (the method descriptor's own `$self` comes first)
                    assert _params(m, method=True) == _actual(getattr(_native.Preview, m.name))[1:], f"Preview.{m.name}"
                checked += 1
    assert checked >= 45
