"""TransLinear: sizes, zero-init, conditioning, batch independence, U-Net skips."""
from __future__ import annotations

import math

import pytest
import torch

from conftest import build_net
from export.config import ModelConfig, get_preset, preset_names
from export.model import TransLinear, count_parameters, timestep_embedding


def _inputs(preset, B=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    L, C = preset.dataset.n_pre, preset.dataset.channels
    return (torch.randn(B, L, C, generator=g), torch.randint(1, 1000, (B,), generator=g),
            torch.randn(B, L, C, generator=g))


@pytest.mark.parametrize("name,expected", [("h36m-paper", 28.4e6), ("humaneva-paper", 14.5e6)])
def test_paper_parameter_counts(name, expected):
    p = get_preset(name)
    with torch.device("meta"):
        net = TransLinear(p.model, p.dataset.n_pre, p.dataset.channels)
    n = count_parameters(net)
    assert abs(n - expected) <= 0.1e6, n


def test_paper_preset_shapes():
    h, e = get_preset("h36m-paper"), get_preset("humaneva-paper")
    assert (h.model.d_model, h.model.ff, h.model.layers, h.model.heads, h.model.dropout) == (512, 1024, 8, 8, 0.2)
    assert (e.model.d_model, e.model.ff, e.model.layers, e.model.heads, e.model.dropout) == (512, 1024, 4, 8, 0.2)
    assert (h.dataset.t_his, h.dataset.t_pred, h.dataset.n_pre, h.dataset.channels) == (25, 100, 20, 48)
    assert (e.dataset.t_his, e.dataset.t_pred, e.dataset.n_pre, e.dataset.channels) == (15, 60, 10, 42)
    assert (h.train.mod_train, h.mod_test, e.train.mod_train, e.mod_test) == (0.8, 1.0, 1.0, 0.5)


def test_unknown_preset_lists_valid_names():
    with pytest.raises(ValueError) as ei:
        get_preset("h36m-papr")
    msg = str(ei.value)
    assert "h36m-papr" in msg
    for n in preset_names():
        assert n in msg
    assert {"h36m-paper", "humaneva-paper", "tiny-test"} <= set(preset_names())


def test_untrained_net_outputs_zeros(tiny_preset):
    net = build_net(tiny_preset, seed=None)
    x, t, c = _inputs(tiny_preset)
    with torch.no_grad():
        out = net(x, t, c, torch.tensor([1.0, 0.0, 1.0]))
    assert out.shape == x.shape
    assert torch.count_nonzero(out) == 0
    # the zero-initialised layers that make it so
    assert torch.count_nonzero(net.out.weight) == 0 and torch.count_nonzero(net.out.bias) == 0
    for blk in net.blocks:
        assert torch.count_nonzero(blk.ffn.linear2.weight) == 0
        assert torch.count_nonzero(blk.sa.proj_out.out_layers[-1].weight) == 0
        assert torch.count_nonzero(blk.ffn.proj_out.out_layers[-1].weight) == 0


def test_untrained_blocks_are_identity(tiny_preset):
    net = build_net(tiny_preset, seed=None)
    h = torch.randn(2, tiny_preset.dataset.n_pre, tiny_preset.model.d_model)
    emb = torch.randn(2, tiny_preset.model.d_model)
    with torch.no_grad():
        for blk in net.blocks:
            assert torch.equal(blk(h, emb), h)


def test_randomized_output_depends_on_t(tiny_net, tiny_preset):
    x, _, c = _inputs(tiny_preset, B=2)
    m = torch.ones(2)
    with torch.no_grad():
        a = tiny_net(x, torch.tensor([10, 10]), c, m)
        b = tiny_net(x, torch.tensor([900, 900]), c, m)
    assert (a - b).abs().max() > 1e-4


def test_randomized_output_depends_on_cond_only_when_mask_is_1(tiny_net, tiny_preset):
    x, t, c = _inputs(tiny_preset, B=2)
    c2 = c + torch.randn_like(c)
    with torch.no_grad():
        on1, on2 = tiny_net(x, t, c, torch.ones(2)), tiny_net(x, t, c2, torch.ones(2))
        off1, off2 = tiny_net(x, t, c, torch.zeros(2)), tiny_net(x, t, c2, torch.zeros(2))
        off0 = tiny_net(x, t, torch.zeros_like(c), torch.zeros(2))
    assert (on1 - on2).abs().max() > 1e-4
    assert torch.equal(off1, off2)
    assert torch.equal(off1, off0)
    # dropping the condition drops the whole Linear term (bias included): cond = 0 with
    # mask 1 still adds the bias, so it differs from mask 0
    with torch.no_grad():
        on0 = tiny_net(x, t, torch.zeros_like(c), torch.ones(2))
    assert (on0 - off0).abs().max() > 1e-6


def test_randomized_output_depends_on_x(tiny_net, tiny_preset):
    x, t, c = _inputs(tiny_preset, B=2)
    with torch.no_grad():
        a = tiny_net(x, t, c, torch.ones(2))
        b = tiny_net(x + 0.5, t, c, torch.ones(2))
    assert (a - b).abs().max() > 1e-4


def test_batch_independence(tiny_net, tiny_preset):
    x, t, c = _inputs(tiny_preset, B=4, seed=5)
    m = torch.tensor([1.0, 0.0, 1.0, 0.0])
    with torch.no_grad():
        full = tiny_net(x, t, c, m)
        for i in range(4):
            row = tiny_net(x[i:i + 1], t[i:i + 1], c[i:i + 1], m[i:i + 1])
            assert torch.allclose(full[i:i + 1], row, atol=1e-6, rtol=0), i


def test_timestep_embedding_formula():
    d = 8
    t = torch.tensor([0, 3, 250])
    e = timestep_embedding(t, d)
    assert e.shape == (3, 8)
    # t = 0: cos half all 1, sin half all 0
    assert torch.equal(e[0], torch.tensor([1.0] * 4 + [0.0] * 4))
    for row, tv in zip(e[1:], [3, 250]):
        for k in range(4):
            f = math.exp(-math.log(10000.0) * k / 4)
            assert row[k].item() == pytest.approx(math.cos(tv * f), abs=1e-5)
            assert row[4 + k].item() == pytest.approx(math.sin(tv * f), abs=1e-5)


def test_odd_layer_count_raises():
    with pytest.raises(ValueError, match="even"):
        TransLinear(ModelConfig(16, 32, 3, 2, 0.0), 20, 48)


def _manual_forward(net, x, t, cond, cond_mask, order):
    """Forward with an explicit skip pairing: layer i (second half) adds the input of
    layer order[i]."""
    B = x.shape[0]
    emb = net.time_embed(timestep_embedding(t, net.cfg.d_model))
    emb = emb + cond_mask[:, None] * net.cond_embed(cond.reshape(B, -1))
    h = net.joint_embed(x) + net.sequence_embedding[None]
    inputs = []
    for i, blk in enumerate(net.blocks):
        inputs.append(h)
        h = blk(h, emb)
        if i in order:
            h = h + inputs[order[i]]
    return net.out(h)


@pytest.mark.parametrize("layers", [2, 4])
def test_unet_skips_pair_layers_last_in_first_out(layers, tiny_preset):
    cfg = ModelConfig(32, 64, layers, 4, 0.0)
    net = TransLinear(cfg, tiny_preset.dataset.n_pre, tiny_preset.dataset.channels)
    from export.model import randomize_
    randomize_(net, seed=3, std=0.2).eval()
    x, t, c = _inputs(tiny_preset, B=2)
    m = torch.tensor([1.0, 0.0])
    # LIFO: with 4 layers, layer 2 adds layer 1's input and layer 3 adds layer 0's
    lifo = {layers - 1 - j: j for j in range(layers // 2)}
    fifo = {layers // 2 + j: j for j in range(layers // 2)}
    with torch.no_grad():
        out = net(x, t, c, m)
        ref = _manual_forward(net, x, t, c, m, lifo)
        noskip = _manual_forward(net, x, t, c, m, {})
    assert torch.allclose(out, ref, atol=1e-6, rtol=0)
    assert (out - noskip).abs().max() > 1e-4
    if layers == 4:
        other = _manual_forward(net, x, t, c, m, fifo)
        assert (out - other).abs().max() > 1e-4


def test_dropout_is_active_in_train_mode_only():
    p = get_preset("h36m-web")     # dropout 0.1
    cfg = ModelConfig(32, 64, 2, 4, 0.5)
    net = TransLinear(cfg, p.dataset.n_pre, p.dataset.channels)
    from export.model import randomize_
    randomize_(net, seed=0, std=0.1)
    x, t, c = _inputs(p, B=2)
    m = torch.ones(2)
    with torch.no_grad():
        net.eval()
        assert torch.equal(net(x, t, c, m), net(x, t, c, m))
        net.train()
        torch.manual_seed(0)
        a = net(x, t, c, m)
        b = net(x, t, c, m)
    assert (a - b).abs().max() > 1e-6
