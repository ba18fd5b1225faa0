"""GSAC's ``matmul_precision``: validated, in force inside ``train`` only, close to full float32."""

import copy

import numpy as np
import pytest
import torch as th

from sb3_delayed import GSAC
from sb3_delayed.gsac import precision as float_modes
from sb3_delayed.gsac.precision import check_matmul_precision, cpu_supports_bf16, matmul_precision

NET = {"net_arch": [64, 64]}
needs_bf16 = pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no bfloat16 instructions")


def cpu_precision() -> str:
    return th.backends.mkldnn.matmul.fp32_precision


@pytest.mark.parametrize("value", ["fp16", "tf32", "BF16", 16])
def test_bad_matmul_precision(value):
    with pytest.raises(ValueError, match="matmul_precision"):
        GSAC("MlpPolicy", "Pendulum-v1", matmul_precision=value)


def test_bf16_needs_a_cpu_with_bf16(monkeypatch):
    monkeypatch.setattr(float_modes, "cpu_supports_bf16", lambda: False)
    with pytest.raises(ValueError, match="bfloat16 instructions"):
        GSAC("MlpPolicy", "Pendulum-v1", matmul_precision="bf16")
    assert check_matmul_precision("ieee", "cpu") == "ieee"
    assert check_matmul_precision(None, "cpu") is None


@pytest.fixture
def fresh_probe():
    """``cpu_supports_bf16`` measured anew inside the test, and again after it (its answer is cached)."""
    float_modes.cpu_supports_bf16.cache_clear()
    yield
    float_modes.cpu_supports_bf16.cache_clear()


@pytest.mark.parametrize(
    "onednn_reports, products_round, supported",
    [(True, True, True), (True, False, False), (False, True, False), (False, False, False)],
)
def test_bf16_is_decided_by_the_products_effect(
    onednn_reports, products_round, supported, monkeypatch, fresh_probe
):
    # oneDNN reporting bf16 (AVX-512F can convert) is not enough: the product must be a bf16 product
    monkeypatch.setattr(float_modes, "_mkldnn_reports_bf16", lambda: onednn_reports)
    monkeypatch.setattr(float_modes, "_bf16_products_round", lambda: products_round)
    assert float_modes.cpu_supports_bf16() is supported
    if supported:
        assert check_matmul_precision("bf16", "cpu") == "bf16"
    else:
        with pytest.raises(ValueError, match="bfloat16 instructions .*AVX512-BF16 or AMX"):
            check_matmul_precision("bf16", "cpu")
        with pytest.raises(ValueError, match="bfloat16 instructions"):
            GSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=NET, matmul_precision="bf16")


@pytest.mark.parametrize(
    "flags, says",
    [
        ({"avx2", "avx512f"}, "neither avx512_bf16 nor amx_bf16"),
        # an AMD EPYC listing avx512_bf16 whose oneDNN float32 products under the setting stay float32
        ({"avx512f", "avx512_bf16"}, "lists avx512_bf16, which oneDNN.s float32 kernels do not use"),
    ],
)
def test_the_refusal_names_what_the_cpu_lacks(flags, says, monkeypatch, fresh_probe):
    monkeypatch.setattr(float_modes, "_mkldnn_reports_bf16", lambda: True)
    monkeypatch.setattr(float_modes, "_bf16_products_round", lambda: False)
    monkeypatch.setattr(float_modes, "cpu_flags", lambda: frozenset(flags))
    with pytest.raises(ValueError, match=says):
        check_matmul_precision("bf16", "cpu")


def test_the_real_probe_agrees_with_a_product_on_this_machine(fresh_probe):
    generator = th.Generator().manual_seed(1)
    a, b = th.randn(128, 256, generator=generator), th.randn(256, 96, generator=generator)
    th.backends.mkldnn.matmul.fp32_precision = "bf16"
    try:
        under_bf16 = a @ b
    finally:
        th.backends.mkldnn.matmul.fp32_precision = "none"
    # bfloat16 inputs (8 mantissa bits) move a product by ~1e-3 of its scale; oneDNN's float32 kernel, taken
    # under the setting on a CPU without bf16 units, only reorders the sums (~1e-6): not bit-equal either
    full = a @ b
    relative_change = ((under_bf16 - full).abs().max() / full.abs().max()).item()
    assert cpu_supports_bf16() == (relative_change > 1e-4)
    assert cpu_precision() == "none"  # the probe restores the setting


def test_cpu_flags_are_read_once_and_are_strings():
    flags = float_modes.cpu_flags()
    assert isinstance(flags, frozenset) and all(isinstance(flag, str) for flag in flags)
    assert float_modes.cpu_flags() is flags


@pytest.mark.parametrize("precision, seen_inside", [("bf16", "bf16"), ("ieee", "ieee"), (None, "none")])
def test_train_sets_the_precision_and_restores_it(precision, seen_inside, monkeypatch):
    monkeypatch.setattr(float_modes, "cpu_supports_bf16", lambda: True)  # the flag itself exists on every CPU
    model = GSAC(
        "MlpPolicy", "Pendulum-v1", delay=1, learning_starts=50, batch_size=32, policy_kwargs=NET,
        matmul_precision=precision,
    )  # fmt: skip
    seen = []
    step = model.critic.optimizer.step
    monkeypatch.setattr(model.critic.optimizer, "step", lambda: (seen.append(cpu_precision()), step())[1])
    assert cpu_precision() == "none"
    model.learn(60)
    assert seen and set(seen) == {seen_inside}
    assert cpu_precision() == "none"


def test_context_restores_the_callers_setting_after_an_error():
    th.backends.mkldnn.matmul.fp32_precision = "ieee"
    try:
        with pytest.raises(RuntimeError, match="inside"), matmul_precision("bf16"):
            assert cpu_precision() == "bf16"
            raise RuntimeError("inside")
        assert cpu_precision() == "ieee"
        with matmul_precision(None):
            assert cpu_precision() == "ieee"
    finally:
        th.backends.mkldnn.matmul.fp32_precision = "none"


@needs_bf16
def test_bf16_products_are_rounded_inputs_accumulated_in_float32():
    generator = th.Generator().manual_seed(0)
    a, b = th.randn(64, 256, generator=generator), th.randn(256, 32, generator=generator)
    exact = a.double() @ b.double()
    rounded = (a.bfloat16().double() @ b.bfloat16().double()).float()
    with matmul_precision("bf16"):
        product = a @ b
    assert not th.equal(product, a @ b)  # the setting is in force
    # bf16-rounded inputs, float32 accumulation: equal to the rounded product up to float32 sums
    th.testing.assert_close(product, rounded, rtol=1e-4, atol=1e-4)
    relative = ((product.double() - exact).norm() / exact.norm()).item()
    assert 1e-4 < relative < 1e-2


@needs_bf16
def test_a_bf16_update_is_close_to_the_float32_update():
    base = GSAC(
        "MlpPolicy", "Pendulum-v1", delay=1, learning_starts=64, batch_size=64, policy_kwargs=NET, seed=3
    )
    base.learn(80)
    updates = {}
    for precision in ("ieee", "bf16"):
        model = copy.deepcopy(base)
        model.matmul_precision = precision
        before = [param.detach().clone() for param in model.policy.parameters()]
        np.random.seed(5)
        th.manual_seed(5)
        model.train(gradient_steps=1, batch_size=64)
        updates[precision] = th.cat(
            [
                (param.detach() - old).reshape(-1)
                for param, old in zip(model.policy.parameters(), before, strict=True)
            ]
        )
    ieee, bf16 = updates["ieee"], updates["bf16"]
    assert not th.equal(ieee, bf16)
    # the same batch and noise: the weight changes agree in direction and size to 1e-3 and 1%
    cosine = th.nn.functional.cosine_similarity(ieee, bf16, dim=0).item()
    assert cosine > 0.999
    assert abs(bf16.norm().item() / ieee.norm().item() - 1) < 0.01


def test_matmul_precision_is_saved(tmp_path, monkeypatch):
    monkeypatch.setattr(float_modes, "cpu_supports_bf16", lambda: True)
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, policy_kwargs=NET, matmul_precision="bf16")
    model.save(tmp_path / "model.zip")
    assert GSAC.load(tmp_path / "model.zip").matmul_precision == "bf16"


def test_loading_on_a_cpu_without_bf16_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(float_modes, "cpu_supports_bf16", lambda: True)
    GSAC("MlpPolicy", "Pendulum-v1", delay=1, policy_kwargs=NET, matmul_precision="bf16").save(
        tmp_path / "m.zip"
    )
    monkeypatch.setattr(float_modes, "cpu_supports_bf16", lambda: False)
    with pytest.raises(ValueError, match="bfloat16 instructions"):
        GSAC.load(tmp_path / "m.zip")
    # the way out: load it with another precision
    loaded = GSAC.load(tmp_path / "m.zip", custom_objects={"matmul_precision": None})
    assert loaded.matmul_precision is None
