"""Every public function and method of the domain package documents its parameters (numpydoc
``Parameters`` section), as python-control's docstring test asks of its own."""

import importlib
import inspect
import pkgutil
import re

import orftpc_cosim
from master.component import Component


def public_callables():
    """``(qualified name, callable, owner)``: every public function, class (its constructor)
    and method of the package; ``owner`` is a method's class, else ``None``."""
    for info in pkgutil.walk_packages(orftpc_cosim.__path__, "orftpc_cosim."):
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj, None
            elif inspect.isfunction(getattr(obj, "py_func", None)):  # compiled with numba
                yield f"{module.__name__}.{name}", obj.py_func, None
            elif inspect.isclass(obj):
                yield f"{module.__name__}.{name}", obj, None  # the constructor's parameters
                for mname, meth in vars(obj).items():
                    if mname.startswith("_") or not inspect.isfunction(meth):
                        continue
                    if hasattr(Component, mname):  # the interface's verbs, documented there
                        continue
                    yield f"{module.__name__}.{name}.{mname}", meth, obj


def inherited(owner, name: str) -> set[str]:
    """The parameters the base classes document for the method ``name`` they define (an
    override documents only what it adds)."""
    return set().union(*(documented(inspect.getdoc(vars(base)[name]) or "")
                         for base in owner.__mro__[1:] if name in vars(base)))


def documented(doc: str) -> set[str]:
    """Names listed in the Parameters (or Attributes) sections: unindented lines
    ``name : type``, ``a, b : type`` or ``a, b`` (a description follows, indented)."""
    names = set()
    for section in re.findall(r"(?:Parameters|Attributes)\n-+\n(.*?)(?:\n[A-Z]\w+\n-+|\Z)",
                              doc, re.S):
        for line in section.splitlines():
            m = re.match(r"([\w*]+(?:\s*,\s*[\w*]+)*)\s*(?::|$)", line)
            if m:
                names |= {n.strip().lstrip("*") for n in m.group(1).split(",")}
    return names


def field_docstrings(cls) -> set[str]:
    """Dataclass fields followed by their own docstring (do-mpc's settings style)."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return set()
    return set(re.findall(r"^\s+(\w+)\s*:[^\n]*\n\s+(?:r?\"\"\"|\")", source, re.M))


def parameters(obj) -> list[str]:
    target = obj.__init__ if inspect.isclass(obj) else obj
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return []
    return [p for p in sig.parameters if p not in ("self", "cls")
            and sig.parameters[p].kind not in (inspect.Parameter.VAR_POSITIONAL,
                                               inspect.Parameter.VAR_KEYWORD)]


def test_every_public_function_documents_its_parameters():
    missing = []
    for qualname, obj, owner in public_callables():
        params = [p for p in parameters(obj) if not p.startswith("_")]
        if inspect.isclass(obj) and (obj.__init__ is object.__init__ or not params):
            continue
        doc = inspect.getdoc(obj) or ""
        if not doc:
            missing.append(f"{qualname}: no docstring")
            continue
        known = documented(doc) | (field_docstrings(obj) if inspect.isclass(obj) else set())
        if inspect.isclass(obj):  # fields a base class documents
            for base in obj.__mro__[1:]:
                known |= documented(inspect.getdoc(base) or "") | field_docstrings(base)
        if owner is not None:
            known |= inherited(owner, obj.__name__)
        undocumented = [p for p in params if p not in known]
        if undocumented:
            missing.append(f"{qualname}: parameters {undocumented} not documented")
    assert not missing, f"{len(missing)} undocumented:\n" + "\n".join(missing)
