"""Shapes of every head, HEF (Eq. 4-6) and TGP (Eq. 7-8) properties."""

from __future__ import annotations

import pytest
import torch

from php_cli.model.config import PRESETS, preset
from php_cli.model.hef import HEF, hef_literal
from php_cli.model.network import PHPNet


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_head_has_the_papers_shape(name):
    torch.manual_seed(0)
    cfg = preset(name, nd=7, np=6)
    net = PHPNet(cfg).eval()
    w, h = cfg.image_size
    b = 2
    with torch.inference_mode():
        out = net(torch.randint(0, 255, (b, 4, 3, h, w), dtype=torch.uint8), torch.tensor([[10.0, 2.0], [20.0, -5.0]]))
    assert out["points"].shape == (b, 7, 6, 2)
    assert out["exist"].shape == out["int"].shape == out["dir"].shape == (b, 7)
    assert out["occ"].shape == out["plan"].shape == (b, 7, 6)
    assert out["speed"].shape == (b,)
    assert out["signal"].shape == (b, 4)
    # points are bounded to the BEV range of the config (-20..40 x, -30..30 y)
    assert float(out["points"][..., 0].min()) >= -20.0 and float(out["points"][..., 0].max()) <= 40.0
    assert float(out["points"][..., 1].min()) >= -30.0 and float(out["points"][..., 1].max()) <= 30.0
    assert float(out["speed"].min()) >= 0.0


def test_hef_with_gamma_zero_returns_the_double_edge_features_unchanged():
    torch.manual_seed(1)
    f_int, f_dir = torch.randn(2, 5, 8), torch.randn(2, 5, 8)
    f_occ, f_de = torch.randn(2, 5, 4, 8), torch.randn(2, 5, 4, 8)
    hef = HEF()
    assert float(hef.gamma.detach()) == 0.0
    assert torch.equal(hef(f_int, f_dir, f_occ, f_de), f_de)


def test_hef_attention_rows_sum_to_one_and_match_the_literal_equations():
    torch.manual_seed(2)
    nd, n, e = 5, 4, 8
    f_int, f_dir = torch.randn(2, nd, e), torch.randn(2, nd, e)
    f_occ, f_de = torch.randn(2, nd, n, e), torch.randn(2, nd, n, e)
    gamma = torch.tensor(0.7)
    plan_literal, prob = hef_literal(f_int, f_dir, f_occ, f_de, gamma)
    assert prob.shape == (2, nd * n, nd * n)
    assert torch.allclose(prob.sum(-1), torch.ones(2, nd * n), atol=1e-6)
    lane = HEF.lane_attention(f_int, f_dir)
    assert torch.allclose(lane.sum(-1), torch.ones(2, nd), atol=1e-6)
    # the N_p x N_p block of lanes (i, k) is lane[i, k] / N_p in every entry
    assert torch.allclose(prob[:, 0, :n], (lane[:, 0, 0] / n)[:, None].expand(2, n), atol=1e-6)
    hef = HEF()
    with torch.no_grad():
        hef.gamma.fill_(0.7)
    assert torch.allclose(hef(f_int, f_dir, f_occ, f_de), plan_literal, atol=1e-5)


def _plan(net, target):
    torch.manual_seed(3)
    cfg = net.cfg
    w, h = cfg.image_size
    images = torch.randint(0, 255, (1, 4, 3, h, w), dtype=torch.uint8, generator=torch.Generator().manual_seed(4))
    with torch.inference_mode():
        return net(images, torch.tensor([target]))


def test_tgp_output_follows_the_target_point_and_no_tgp_removes_that_path():
    torch.manual_seed(5)
    net = PHPNet(preset("tiny")).eval()
    a, b = _plan(net, [30.0, 10.0]), _plan(net, [5.0, -20.0])
    assert not torch.allclose(a["plan"], b["plan"])
    # the other heads do not read the target point
    assert torch.equal(a["points"], b["points"]) and torch.equal(a["occ"], b["occ"])
    torch.manual_seed(5)
    plain = PHPNet(preset("tiny", tgp=False)).eval()
    assert plain.tgp is None
    a, b = _plan(plain, [30.0, 10.0]), _plan(plain, [5.0, -20.0])
    assert torch.equal(a["plan"], b["plan"])


def test_no_hef_removes_the_fusion_module():
    assert PHPNet(preset("tiny", hef=False)).hef is None
    assert PHPNet(preset("tiny")).hef is not None
