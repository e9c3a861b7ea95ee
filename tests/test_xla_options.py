"""The XLA options jaxsv sets (jaxsv/xla_options.py): added where the user named none, the
user's own setting kept, and accepted by XLA in a fresh process that imports jaxsv."""

import os
import subprocess
import sys

import pytest

from jaxsv import xla_options


def test_defaults_are_added_and_a_users_own_setting_wins():
    env = {}
    assert xla_options.apply(env) == "--xla_cpu_use_fusion_emitters=false"
    assert xla_options.apply(env) == "--xla_cpu_use_fusion_emitters=false"  # idempotent
    assert env["PJRT_NPROC"] == "1"
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert xla_options.apply(env) == "--xla_force_host_platform_device_count=2 --xla_cpu_use_fusion_emitters=false"
    assert "PJRT_NPROC" not in env  # several devices: each runs on a thread of its own, the pool as XLA sizes it
    for own in ("--xla_cpu_use_fusion_emitters=true", "--xla_cpu_use_fusion_emitters"):
        env = {"XLA_FLAGS": own}
        assert xla_options.apply(env) == own
    for own in ({"PJRT_NPROC": "4"}, {"NPROC": "4"}, {"JAX_NUM_CPU_DEVICES": "2"}):
        env = dict(own)
        xla_options.apply(env)
        assert {k: v for k, v in env.items() if k != "XLA_FLAGS"} == own


def test_a_fresh_process_that_imports_jaxsv_runs_with_them():
    """``import jaxsv`` puts the option in ``XLA_FLAGS`` before JAX's first computation, when
    XLA parses it, and XLA accepts it (an option it does not know aborts the process); XLA's
    intra-op pool is then one thread (Linux, where ``/proc`` names the threads)."""
    code = ("import os, jaxsv, jax.numpy as jnp; print(float(jnp.arange(3.0).sum())); print(os.environ['XLA_FLAGS']); "
            "d = '/proc/self/task'; names = [open(f'{d}/{t}/comm').read().strip() for t in os.listdir(d)] "
            "if os.path.isdir(d) else []; print(sum(n.endswith('XLAEigen') for n in names) if names else 'unknown')")
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "PJRT_NPROC", "NPROC", "JAX_NUM_CPU_DEVICES")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    total, flags, pool = out.stdout.split()
    assert (total, flags) == ("3.0", "--xla_cpu_use_fusion_emitters=false")
    if pool == "unknown":
        pytest.skip("no /proc to count XLA's threads")
    assert pool == "1"
