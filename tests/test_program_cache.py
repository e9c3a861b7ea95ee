"""Traced programs kept on disk (jaxsv.program_cache): a later process loads a stored program
instead of tracing the function again, with the same result; what cannot be stored runs as
equinox.filter_jit. A "later process" is a fresh decorated copy of the same function here (its
own empty memory), reading the same store."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxsv import program_cache
from jaxsv.program_cache import persistent_jit

TRACES = []


class Gain(eqx.Module):
    k: float = eqx.field(static=True)
    offset: jnp.ndarray

    def __call__(self, x):
        return self.k * x + self.offset


def _power(model, x, n: int):
    TRACES.append(n)  # runs once per trace
    return {"y": model(x) ** n, "label": f"power {n}", "ok": jnp.all(jnp.isfinite(x))}


@pytest.fixture
def store(tmp_path):
    before = program_cache.folder()
    program_cache.enable(tmp_path / "programs")
    yield tmp_path / "programs"
    program_cache.enable(before)


def test_a_later_process_loads_the_program_without_tracing_and_gets_the_same_result(store):
    model, x = Gain(2.0, jnp.asarray(1.0)), jnp.arange(3.0)
    TRACES.clear()
    first = persistent_jit(_power)(model, x, 2)
    assert TRACES == [2] and len(list(store.iterdir())) == 1
    later = persistent_jit(_power)  # a new process: nothing in memory, the store on disk
    out = later(model, x, 2)
    assert TRACES == [2]  # loaded, not traced
    np.testing.assert_array_equal(out["y"], [1.0, 9.0, 25.0])
    np.testing.assert_array_equal(out["y"], first["y"])
    assert out["label"] == "power 2" and bool(out["ok"])  # what is not an array comes back as it was
    out = later(Gain(2.0, jnp.asarray(-1.0)), x + 1.0, 2)  # new values of the arrays: the same program
    assert TRACES == [2]
    np.testing.assert_array_equal(out["y"], [1.0, 9.0, 25.0])


def test_another_static_value_or_shape_is_another_program(store):
    f = persistent_jit(_power)
    TRACES.clear()
    f(Gain(2.0, jnp.asarray(0.0)), jnp.arange(3.0), 2)
    f(Gain(3.0, jnp.asarray(0.0)), jnp.arange(3.0), 2)  # a static field
    f(Gain(2.0, jnp.asarray(0.0)), jnp.arange(3.0), 3)  # a Python argument
    out = f(Gain(2.0, jnp.asarray(0.0)), jnp.arange(4.0), 2)  # a shape
    assert TRACES == [2, 2, 3, 2] and len(list(store.iterdir())) == 4
    np.testing.assert_array_equal(out["y"], [0.0, 4.0, 16.0, 36.0])


def test_inside_a_transformation_it_is_part_of_the_outer_program(store):
    f = persistent_jit(_power)
    model = Gain(2.0, jnp.asarray(0.0))
    g = jax.grad(lambda x: jnp.sum(f(model, x, 2)["y"]))(jnp.arange(3.0))
    np.testing.assert_allclose(g, 8.0 * np.arange(3.0))  # d/dx (2x)^2
    batch = jax.vmap(lambda x: f(model, x, 2)["y"])(jnp.ones((4, 3)))
    np.testing.assert_array_equal(batch, np.full((4, 3), 4.0))
    assert not list(store.iterdir())  # traced arguments: nothing stored


@pytest.mark.parametrize("on", [True, False], ids=["store on", "store off"])
def test_under_eager_vmap_or_grad_it_is_one_compiled_program_and_inline_inside_a_jit(on, tmp_path):
    """Eager ``vmap`` and ``grad`` run a compiled program, traced once for repeated calls (traced
    inline, every call would trace and run operation by operation: a 200-point
    ``simulate_batch`` took 9 s instead of 2); inside an outer ``jit`` the function is part of
    that program, with no nested ``jit`` of its own."""
    before = program_cache.folder()
    program_cache.enable(tmp_path / "programs" if on else None)
    try:
        f = persistent_jit(_power)
        model = Gain(2.0, jnp.asarray(0.0))
        n = 7 if on else 8  # a shape no other test traces (JAX's own cache is per function)
        TRACES.clear()
        for _ in range(2):
            batch = jax.vmap(lambda x: f(model, x, 2)["y"])(jnp.ones((4, n)))
            g = jax.grad(lambda x: jnp.sum(f(model, x, 2)["y"]))(jnp.arange(float(n)))
        np.testing.assert_array_equal(batch, np.full((4, n), 4.0))
        np.testing.assert_allclose(g, 8.0 * np.arange(n))
        assert TRACES == [2]  # one program of the unbatched shape, batched and differentiated; inline: four traces
        jaxpr = jax.make_jaxpr(lambda x: jax.vmap(lambda v: f(model, v, 2)["y"])(x))(jnp.ones((4, 3)))
        assert all(e.primitive.name not in ("pjit", "jit") for e in jaxpr.jaxpr.eqns), jaxpr
    finally:
        program_cache.enable(before)


def test_what_cannot_be_stored_runs_as_filter_jit(store):
    f = persistent_jit(lambda scale, x: scale(x) * 2.0)
    out = f(lambda v: v + 1.0, jnp.arange(3.0))  # a lambda argument does not pickle: no key
    np.testing.assert_array_equal(out, [2.0, 4.0, 6.0])
    assert not list(store.iterdir())
    with pytest.raises(ValueError, match="negative power"):  # an error of the call's own is the caller's
        persistent_jit(_checked)(jnp.arange(3.0), -1)


def _checked(x, n):
    if n < 0:
        raise ValueError("negative power")
    return x ** n


def test_an_unreadable_stored_file_is_exported_anew(store):
    model, x = Gain(2.0, jnp.asarray(0.0)), jnp.arange(3.0)
    persistent_jit(_power)(model, x, 2)
    (path,) = store.iterdir()
    path.write_bytes(b"not a program")
    TRACES.clear()
    out = persistent_jit(_power)(model, x, 2)
    assert TRACES == [2]
    np.testing.assert_array_equal(out["y"], [0.0, 4.0, 16.0])
    assert path.read_bytes() != b"not a program"


def test_off_it_stores_nothing(tmp_path):
    before = program_cache.folder()
    program_cache.enable(None)
    try:
        TRACES.clear()
        out = persistent_jit(_power)(Gain(2.0, jnp.asarray(0.0)), jnp.arange(5.0), 2)  # a shape no other test uses
        assert TRACES == [2] and program_cache.folder() is None
        np.testing.assert_array_equal(out["y"], [0.0, 4.0, 16.0, 36.0, 64.0])
    finally:
        program_cache.enable(before)


def _user_module(folder, name, formula):
    """A user's module on disk, outside the installed packages, defining ``Scale``."""
    import importlib
    import sys

    (folder / f"{name}.py").write_text(
        "import equinox as eqx\n\n\n"
        "class Scale(eqx.Module):\n"
        "    def __call__(self, x):\n"
        f"        return {formula}\n")
    importlib.invalidate_caches()
    if name in sys.modules:
        return importlib.reload(sys.modules[name])
    return importlib.import_module(name)


def test_a_changed_user_module_is_traced_anew(store, tmp_path, monkeypatch):
    import sys

    monkeypatch.syspath_prepend(str(tmp_path))
    name = "jaxsv_probe_user_system"
    x = jnp.arange(3.0)
    try:
        user = _user_module(tmp_path, name, "2.0 * x")
        TRACES.clear()
        np.testing.assert_array_equal(persistent_jit(_power)(user.Scale(), x, 1)["y"], [0.0, 2.0, 4.0])
        user = _user_module(tmp_path, name, "3.0 * x + 0.0")  # edited (another length: no stale bytecode), same names
        np.testing.assert_array_equal(persistent_jit(_power)(user.Scale(), x, 1)["y"], [0.0, 3.0, 6.0])
        assert TRACES == [1, 1] and len(list(store.iterdir())) == 2
    finally:
        sys.modules.pop(name, None)


def test_code_without_a_source_file_is_never_stored(store):
    import sys
    import types

    module = types.ModuleType("jaxsv_probe_notebook")  # as a notebook's cell: no file whose changes a key could see
    exec("import equinox as eqx\nclass Scale(eqx.Module):\n    def __call__(self, x):\n        return 5.0 * x\n",
         module.__dict__)
    sys.modules[module.__name__] = module
    try:
        out = persistent_jit(_power)(module.Scale(), jnp.arange(3.0), 1)
    finally:
        del sys.modules[module.__name__]
    np.testing.assert_array_equal(out["y"], [0.0, 5.0, 10.0])
    assert not list(store.iterdir())


class Named(eqx.Module):
    names: tuple = eqx.field(static=True)

    def __call__(self, x):
        return x * len(self.names)


def test_equal_arguments_are_one_key_whether_or_not_they_are_one_object(store):
    one = "".join(["cur", "rent"])
    shared = Named((one, one))  # one string object twice
    equal = Named(("".join(["cur", "rent"]), "".join(["curr", "ent"])))  # two equal ones
    assert shared.names[0] is shared.names[1] and equal.names[0] is not equal.names[1]
    TRACES.clear()
    persistent_jit(_power)(shared, jnp.arange(3.0), 1)
    out = persistent_jit(_power)(equal, jnp.arange(3.0), 1)  # a later process, where the names are two objects
    assert TRACES == [1] and len(list(store.iterdir())) == 1
    np.testing.assert_array_equal(out["y"], [0.0, 2.0, 4.0])
