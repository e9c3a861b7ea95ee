"""The XLA options jaxsv sets (jaxsv/xla_options.py): added where the user named none, the
user's own setting kept, and accepted by XLA in a fresh process that imports jaxsv."""

import os
import subprocess
import sys

from jaxsv import xla_options


def test_defaults_are_added_and_a_users_own_setting_wins():
    env = {}
    assert xla_options.apply(env) == "--xla_cpu_use_fusion_emitters=false"
    assert xla_options.apply(env) == "--xla_cpu_use_fusion_emitters=false"  # idempotent
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert xla_options.apply(env) == "--xla_force_host_platform_device_count=2 --xla_cpu_use_fusion_emitters=false"
    for own in ("--xla_cpu_use_fusion_emitters=true", "--xla_cpu_use_fusion_emitters"):
        env = {"XLA_FLAGS": own}
        assert xla_options.apply(env) == own


def test_a_fresh_process_that_imports_jaxsv_runs_with_them():
    """``import jaxsv`` puts the option in ``XLA_FLAGS`` before JAX's first computation, when
    XLA parses it, and XLA accepts it (an option it does not know aborts the process)."""
    code = ("import os, jaxsv, jax.numpy as jnp; print(float(jnp.arange(3.0).sum())); print(os.environ['XLA_FLAGS'])")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["3.0", "--xla_cpu_use_fusion_emitters=false"]
