"""Docstring and type-hint coverage of the public API (``import ironbird as ib``) and of the package.

    python tools/api_coverage.py [--json] [--missing]

* the public API: every name of ``ironbird.__all__`` and, for a class, its public methods and
  properties (defined in ironbird, not inherited from object/dataclass machinery);
* the package: every public function, class and method of ``src/ironbird`` (names without a leading
  underscore, in modules without one), read from the sources (AST).

A function counts as typed when its return and every parameter but ``self``/``cls`` are annotated
(``*args``/``**kwargs`` too); a class as typed when its ``__init__`` is (or it is a dataclass, whose
fields are annotated by construction).  ``tests/docs/test_public_api.py`` holds the API at 100 %.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
from pathlib import Path

import ironbird

SRC = Path(ironbird.__file__).resolve().parent


def _fn_typed(fn) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return True
    params = [p for n, p in sig.parameters.items() if n not in ("self", "cls")]
    return sig.return_annotation is not inspect.Signature.empty and all(
        p.annotation is not inspect.Parameter.empty for p in params
    )


def api_members() -> list[tuple[str, object, str]]:
    """(qualified name, object, kind) of every public name of the API and of its classes' members."""
    out = []
    for name in ironbird.__all__:
        if name == "__version__":
            continue
        obj = getattr(ironbird, name)
        if inspect.isclass(obj):
            out.append((f"ib.{name}", obj, "class"))
            for mname, member in vars(obj).items():
                if mname.startswith("_") and mname not in ("__init__", "__call__"):
                    continue
                if mname == "__init__" and dataclasses.is_dataclass(obj):
                    continue  # generated from the annotated fields
                if isinstance(member, property):
                    out.append((f"ib.{name}.{mname}", member, "property"))
                elif isinstance(member, (staticmethod, classmethod)):
                    out.append((f"ib.{name}.{mname}", member.__func__, "method"))
                elif inspect.isfunction(member):
                    out.append((f"ib.{name}.{mname}", member, "method"))
        elif callable(obj):
            out.append((f"ib.{name}", obj, "function"))
        else:
            out.append((f"ib.{name}", obj, "data"))
    return out


def api_coverage() -> dict:
    """Docstring and type-hint coverage of the public API, with the names that miss either."""
    doc_missing, type_missing = [], []
    n_doc = n_typed = 0
    for qual, obj, kind in api_members():
        if kind == "data":
            continue  # a constant: documented in the namespace's docstring and the reference
        n_doc += kind != "method" or not qual.endswith("__init__")
        if kind == "property":
            doc = obj.__doc__
            typed = obj.fget is None or "return" in getattr(obj.fget, "__annotations__", {})
        elif kind == "class":
            doc = obj.__doc__
            init = vars(obj).get("__init__")
            typed = dataclasses.is_dataclass(obj) or init is None or _fn_typed(init)
        else:
            doc = obj.__doc__
            typed = _fn_typed(obj)
        if not qual.endswith("__init__") and not (doc and doc.strip()):
            doc_missing.append(qual)
        n_typed += 1
        if not typed:
            type_missing.append(qual)
    return {
        "names": n_typed,
        "docstrings": 1 - len(doc_missing) / max(n_doc, 1),
        "type_hints": 1 - len(type_missing) / max(n_typed, 1),
        "docstring_missing": doc_missing,
        "type_hints_missing": type_missing,
    }


def _public_module(path: Path) -> bool:
    rel = path.relative_to(SRC.parent).with_suffix("").parts
    return not any(p.startswith("_") and p != "__init__" for p in rel)


def _args_typed(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    a = fn.args
    params = [*a.posonlyargs, *a.args, *a.kwonlyargs]
    params = [p for p in params if p.arg not in ("self", "cls")]
    params += [p for p in (a.vararg, a.kwarg) if p is not None]
    return fn.returns is not None and all(p.annotation is not None for p in params)


def _defs(body):
    """Public functions, classes and class members of a module body (recursively into classes)."""
    for node in body:
        kinds = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
        if isinstance(node, kinds) and not node.name.startswith("_"):
            yield node
            if isinstance(node, ast.ClassDef):
                yield from _defs(node.body)


def package_coverage() -> dict:
    """Docstring and type-hint coverage of every public def and class of the package's sources."""
    n = doc = typed = 0
    for path in sorted(SRC.rglob("*.py")):
        if not _public_module(path):
            continue
        for node in _defs(ast.parse(path.read_text(encoding="utf-8")).body):
            if isinstance(node, ast.ClassDef):
                inits = [b for b in node.body if isinstance(b, ast.FunctionDef) and b.name == "__init__"]
                init = inits[0] if inits else None
                is_typed = init is None or _args_typed(init)
            else:
                is_typed = _args_typed(node)
            n += 1
            doc += ast.get_docstring(node) is not None
            typed += is_typed
    return {"names": n, "docstrings": doc / n, "type_hints": typed / n}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--missing", action="store_true", help="list the API names that miss either")
    args = ap.parse_args(argv)
    api, pkg = api_coverage(), package_coverage()
    if args.json:
        print(json.dumps({"api": api, "package": pkg}))
        return 0
    print(
        f"public API (ironbird.__all__ and its classes' members): {api['names']} names, "
        f"docstrings {api['docstrings']:.1%}, type hints {api['type_hints']:.1%}"
    )
    print(
        f"package (every public def and class of src/ironbird): {pkg['names']} names, "
        f"docstrings {pkg['docstrings']:.1%}, type hints {pkg['type_hints']:.1%}"
    )
    if args.missing:
        for q in api["docstring_missing"]:
            print(f"  no docstring: {q}")
        for q in api["type_hints_missing"]:
            print(f"  not typed:    {q}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
