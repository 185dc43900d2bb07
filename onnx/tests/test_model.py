"""Model shapes, the fusion formula, the projector norm, the triplet loss."""
import pytest
import torch

from vatcmr.constants import PRESETS, bundle_configurations, BUNDLE_PAIRS, CONFIGURATIONS, parse_config, config_name
from vatcmr.losses import dominant_ce, triplet_loss
from vatcmr.model import AttentionFusion, AudioEncoder, Projector, ResNetEncoder, make_encoder


def test_robot_encoders_shapes():
    p = PRESETS["robot"]
    v = make_encoder("vision", p).eval()
    a = make_encoder("audio", p).eval()
    assert v(torch.randn(2, 3, p.image_size, p.image_size)).shape == (2, 200)
    assert a(torch.randn(2, 1, p.window_samples)).shape == (2, 200)


def test_the_image_backbones_keep_their_shapes():
    """`small` is the architecture every committed robot checkpoint was trained with (its
    parameters must load unchanged); amendment 13's `patch3` (robot-patch3) maps 64 px through
    a 4x4/4 stem and three stride-2 stages to a 2x2 map before pooling."""
    small = ResNetEncoder("small")
    assert [tuple(v.shape) for k, v in small.state_dict().items() if k.endswith("weight")][:3] == \
        [(16, 3, 3, 3), (16,), (16, 16, 3, 3)]
    assert sum(x.numel() for x in small.parameters()) == 137_016
    p = PRESETS["robot-patch3"]
    enc = make_encoder("vision", p).eval()
    assert p.backbone == "patch3" and p.audio_net == PRESETS["robot"].audio_net
    maps = []
    enc.layers.register_forward_hook(lambda m, i, o: maps.append(tuple(o.shape)))
    assert enc(torch.randn(2, 3, 64, 64)).shape == (2, 200)
    assert maps == [(2, 128, 2, 2)]
    assert enc.stem[0].kernel_size == (4, 4) and enc.stem[0].stride == (4, 4)
    with pytest.raises(ValueError, match="unknown backbone"):
        ResNetEncoder("patch9")


def test_paper_backbone_is_resnet50():
    enc = ResNetEncoder("resnet50")
    n = sum(x.numel() for x in enc.parameters())
    # torchvision resnet50 has 25,557,032 params incl. a 2048x1000 fc; ours ends in 2048x200
    assert n == 25_557_032 - (2048 * 1000 + 1000) + (2048 * 200 + 200)
    assert enc.eval()(torch.randn(1, 3, 246, 246)).shape == (1, 200)
    assert AudioEncoder("reference").eval()(torch.randn(1, 1, 4000)).shape == (1, 200)


def test_fusion_is_the_paper_formula():
    torch.manual_seed(0)
    fu = AttentionFusion().eval()
    a, b = torch.randn(3, 200), torch.randn(3, 200)
    mha = fu.attention
    f1, _ = mha(a[:, None], b[:, None], b[:, None])
    f2, _ = mha(b[:, None], a[:, None], a[:, None])
    assert torch.allclose(fu(a, b), ((f1 + f2) / 2)[:, 0], atol=1e-6)
    assert torch.allclose(fu(a, b), fu(b, a), atol=1e-5)  # symmetric by construction
    assert mha.num_heads == 8


def test_projector_unit_norm():
    pr = Projector().eval()
    y = pr(torch.randn(7, 200) * 5)
    assert torch.allclose(y.norm(dim=1), torch.ones(7), atol=1e-5)


def test_triplet_loss_values():
    f = torch.tensor([[0.0, 0.0]])
    p = torch.tensor([[1.0, 0.0]])
    n = torch.tensor([[0.0, 2.0]])
    assert triplet_loss(f, p, n).item() == pytest.approx(0.0)          # 1 - 4 + 0.5 < 0
    assert triplet_loss(f, n, p).item() == pytest.approx(4 - 1 + 0.5)
    logits = {"audio": torch.tensor([[10.0, 0.0]]), "vision": torch.tensor([[0.0, 10.0]])}
    y = torch.tensor([0])
    assert dominant_ce(logits, "audio", y) < dominant_ce(logits, "vision", y)
    with pytest.raises(ValueError):
        dominant_ce(logits, "touch", y)


def test_hardest_negative_is_the_nearest_other_label():
    from vatcmr.losses import hardest_negatives
    a = torch.tensor([[0.0, 0.0], [5.0, 5.0]])
    cands = torch.tensor([[0.1, 0.0], [1.0, 0.0], [3.0, 0.0], [5.0, 4.0], [4.0, 5.0]])
    labels_a = torch.tensor([0, 1])
    labels_c = torch.tensor([0, 1, 2, 1, 2])
    neg = hardest_negatives(a, cands, labels_a, labels_c)
    # anchor 0 (label 0): the label-0 candidate at 0.1 is skipped, the nearest other is [1, 0]
    assert torch.equal(neg[0], cands[1])
    # anchor 1 (label 1): [5, 4] shares its label, [4, 5] (label 2) is the nearest other
    assert torch.equal(neg[1], cands[4])


def test_bundles_cover_twelve_configurations():
    served = [c for pair in BUNDLE_PAIRS.values() for c in bundle_configurations(pair)]
    assert sorted(served) == sorted(CONFIGURATIONS) and len(set(served)) == 12
    for c in CONFIGURATIONS:
        q, r = parse_config(c)
        assert config_name(q, r) == c
    with pytest.raises(ValueError):
        parse_config("touch+vision->audio")
    with pytest.raises(ValueError):
        parse_config("smell->audio")


def test_log_spectrum_puts_a_tone_in_its_band_whatever_its_loudness():
    from vatcmr.model import LogSpectrum
    front = LogSpectrum(44100).eval()
    t = torch.arange(44100) / 44100
    for f in (200.0, 1000.0, 5000.0):
        tone = torch.sin(2 * torch.pi * f * t).view(1, 1, -1)
        lp = front(tone)
        assert lp.shape == (1, 96, (44100 - 1024) // 256 + 1)
        band = int(lp.mean(2).argmax())
        freqs = 60.0 * (16000.0 / 60.0) ** (torch.arange(96) / 95)
        assert abs(float(freqs[band]) / f - 1) < 0.04          # the nearest band, ~6% apart
        # the force and the microphone gain scale a clip; the layer does not see it
        # (up to the frames where a band's power dips to the layer's floor: here,
        # a tone under white noise 26 dB quieter, which unnormalised would shift by log 400 = 6)
        noisy = tone + 0.1 * torch.randn(tone.shape, generator=torch.Generator().manual_seed(0))
        assert float((front(0.05 * noisy) - front(noisy)).abs().mean()) < 0.05


def test_spectral_audio_encoder_exports_to_onnx_with_parity(tmp_path):
    import onnxruntime as ort
    p = PRESETS["robot-spectral"]
    torch.manual_seed(0)
    enc = make_encoder("audio", p).eval()
    x = torch.randn(2, 1, p.window_samples) * 0.1
    path = tmp_path / "audio.onnx"
    torch.onnx.export(enc, (x,), str(path), opset_version=17, dynamo=False, input_names=["audio"],
                      output_names=["feature"], dynamic_axes={"audio": {0: "n"}, "feature": {0: "n"}})
    got = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"]).run(None, {"audio": x.numpy()})[0]
    with torch.no_grad():
        assert float((torch.from_numpy(got) - enc(x)).abs().max()) < 1e-4


def test_encoder_latency_counts_multiply_adds():
    """The MAC count benches/README.md and amendment 13 quote: the 3x3/2 stem alone is
    32*32 outputs x 16 channels x 27 taps; patch3 has fewer than small."""
    from vatcmr_train.encoder_latency import macs
    assert macs("small") == 12_235_264
    assert 32 * 32 * 16 * 27 < macs("patch3") < macs("small")
