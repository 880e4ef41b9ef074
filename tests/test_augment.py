"""The classifier's training augmentation (terrain.models.components.augment)."""

from __future__ import annotations

import math

import pytest
import torch

from terrain.models import TerrainClassifier
from terrain.models.components import augment_ground
from terrain.models.components.augment import rotate


def test_a_quarter_turn_is_rot90_in_each_direction():
    """The rotation matrix and grid convention: +90° and -90° are torch.rot90 with k = 1 and k = -1 (a sign or
    transposition slip in theta would swap them or shear the image)."""
    x = torch.rand(2, 3, 16, 16)
    y = rotate(x, torch.tensor([math.pi / 2, -math.pi / 2]), mode="bilinear")
    torch.testing.assert_close(y[0], torch.rot90(x[0], 1, (-2, -1)), atol=1e-5, rtol=0)
    torch.testing.assert_close(y[1], torch.rot90(x[1], -1, (-2, -1)), atol=1e-5, rtol=0)


def test_rotation_leaves_no_blank_corners():
    """Borders are reflected: a uniform floor stays uniform at 45° (zero padding would put dark corners, a cue no
    test frame has)."""
    x = torch.full((1, 3, 32, 32), 0.7)
    torch.testing.assert_close(rotate(x, torch.tensor([math.pi / 4])), x, atol=1e-5, rtol=0)


def _flips_and_jitter(x: torch.Tensor) -> torch.Tensor:
    """The augmentation as it was before rotation existed (the draws every earlier result was trained with)."""
    if torch.rand(()) < 0.5:
        x = x.flip(-1)
    if torch.rand(()) < 0.5:
        x = x.flip(-2)
    gain = 1 + 0.2 * (torch.rand(len(x), 1, 1, 1) - 0.5)
    shift = 0.2 * (torch.rand(len(x), 1, 1, 1) - 0.5)
    return x * gain + shift


def test_without_rotation_the_draws_are_those_of_before():
    """rotation "none" consumes the generator exactly as the flips-and-jitter augmentation did, so a run with
    rotation off trains on the same batches as the results recorded before it."""
    x = torch.rand(8, 3, 16, 16)
    for seed in range(4):
        torch.manual_seed(seed)
        expected = _flips_and_jitter(x)
        torch.manual_seed(seed)
        torch.testing.assert_close(augment_ground(x, "none"), expected, atol=0, rtol=0)


def test_any_angle_draws_an_angle_per_image_and_is_seeded():
    x = torch.rand(1, 3, 24, 24).expand(6, -1, -1, -1).contiguous()
    torch.manual_seed(3)
    a = augment_ground(x, "any", jitter=0.0)
    torch.manual_seed(3)
    torch.testing.assert_close(augment_ground(x, "any", jitter=0.0), a, atol=0, rtol=0)
    assert all((a[i] - a[0]).abs().max() > 1e-2 for i in range(1, 6))  # six copies, six angles


def test_quarter_turns_are_exact_and_reach_all_eight_orientations():
    """"quarter" only permutes pixels (no resampling: the texture's fine grain is what tells some floors apart),
    and over a few batches every image meets each of the 8 orientations of the square's symmetry group."""
    x = torch.arange(16.0).reshape(1, 1, 4, 4).expand(64, -1, -1, -1).contiguous()
    orientations = [torch.rot90(t, k, (-2, -1)) for t in (x[0], x[0].transpose(-1, -2)) for k in range(4)]
    seen = set()
    torch.manual_seed(0)
    for _ in range(8):
        out = augment_ground(x, "quarter", jitter=0.0)
        for img in out:
            match = [i for i, o in enumerate(orientations) if torch.equal(img, o)]
            assert len(match) == 1, "not an exact quarter turn or mirror of the input"
            seen.add(match[0])
    assert seen == set(range(8))


def _camera_light(**kwargs) -> torch.Tensor:
    """The factor by which augment_ground's exposure / white balance scaled each pixel value of a batch of 64
    images (per image and channel), against the same draws without them."""
    mean, std = [0.3, 0.25, 0.2], [0.1, 0.08, 0.05]
    m, s = torch.tensor(mean).view(1, 3, 1, 1), torch.tensor(std).view(1, 3, 1, 1)
    x = (torch.rand(64, 3, 8, 8) * 0.5 + 0.1 - m) / s
    torch.manual_seed(0)
    before = augment_ground(x, "quarter")
    next_before = torch.rand(8)
    torch.manual_seed(0)
    after = augment_ground(x, "quarter", channel_mean=mean, channel_std=std, **kwargs)
    # what the generator gives next: the same unless the light drew (a draw at 0 would shift every later batch)
    assert torch.equal(torch.rand(8), next_before) == (not any(kwargs.values()))
    factor = (after * s + m) / (before * s + m)
    torch.testing.assert_close(factor, factor[..., :1, :1].expand_as(factor), atol=1e-4, rtol=0)  # one per image
    return factor[:, :, 0, 0]


def test_camera_light_scales_the_pixel_values_not_the_normalised_ones():
    """Exposure multiplies each image's pixel values (all channels alike) by a factor within 1 +- exposure, white
    balance each channel by one within 1 +- white_balance; applied to the normalised values instead (a missed
    de-normalisation), the factor would differ from pixel to pixel. At 0 both draw nothing: fits without them
    repeat the earlier ones."""
    exposure = _camera_light(exposure=0.3)
    torch.testing.assert_close(exposure, exposure[:, :1].expand_as(exposure), atol=1e-4, rtol=0)
    assert 0.7 - 1e-4 <= exposure.min() and exposure.max() <= 1.3 + 1e-4 and exposure.max() - exposure.min() > 0.4
    balance = _camera_light(white_balance=0.1)
    assert 0.9 - 1e-4 <= balance.min() and balance.max() <= 1.1 + 1e-4
    assert (balance.max(1).values - balance.min(1).values).min() > 0  # the channels of an image differ
    torch.testing.assert_close(_camera_light(exposure=0.0, white_balance=0.0), torch.ones(64, 3), atol=0, rtol=0)


def test_bad_camera_light_settings_are_refused_with_the_reason():
    x = torch.rand(2, 3, 8, 8)
    with pytest.raises(ValueError, match=r"exposure and white_balance change the camera's pixel values: give "
                                         r"channel_mean and channel_std"):
        augment_ground(x, exposure=0.3)
    with pytest.raises(ValueError, match=r"one value per channel \(3\), got 1 and 3"):
        augment_ground(x, white_balance=0.1, channel_mean=[0.3], channel_std=[0.1, 0.1, 0.1])
    for kwargs, got in (({"exposure": 1.5}, "1.5"), ({"white_balance": -0.1}, "-0.1"), ({"exposure": None}, "None")):
        name = next(iter(kwargs))
        with pytest.raises(ValueError, match=rf"{name} must be a number in \[0, 1\) \(the largest relative change of "
                                             rf"the light\), got {got}"):
            TerrainClassifier(2, backbone="resnet18", **kwargs)
        with pytest.raises(ValueError, match=rf"{name} must be a number in \[0, 1\)"):
            augment_ground(x, channel_mean=[0.3] * 3, channel_std=[0.1] * 3, **kwargs)
    with pytest.raises(ValueError, match=r"one value per channel \(3\), got 3 and 2"):
        augment_ground(x, exposure=0.1, channel_mean=[0.3] * 3, channel_std=[0.1, 0.1])
    for preprocessing in (None, {"image_mean": [0.3] * 3}):  # no normalisation, or half of it
        with pytest.raises(ValueError, match=r"exposure and white_balance change the camera's pixel values: they need "
                                             r"preprocessing with the image normalisation's image_mean and image_std"):
            TerrainClassifier(2, backbone="resnet18", white_balance=0.1, preprocessing=preprocessing)


def test_a_training_step_lights_the_batch_with_the_classifiers_own_normalisation(monkeypatch):
    """TerrainClassifier hands augment_ground its settings and the normalisation stored in its preprocessing
    (a key slip would reach augment_ground as None, or light the batch with the wrong statistics)."""
    from terrain.datamodules.preprocessing import ImagePreprocessing
    from terrain.models import classifier as classifier_module

    preprocessing = ImagePreprocessing(16, 16, (0.3, 0.25, 0.2), (0.1, 0.08, 0.05)).to_dict()
    model = TerrainClassifier(2, backbone="resnet18", exposure=0.3, white_balance=0.1, preprocessing=preprocessing)
    seen = {}

    def spy(images, rotation="none", **kwargs):
        seen.update(kwargs, rotation=rotation)
        return augment_ground(images, rotation, **kwargs)

    monkeypatch.setattr(classifier_module, "augment_ground", spy)
    monkeypatch.setattr(model, "log", lambda *a, **k: None)
    loss = model.training_step({"image": torch.rand(4, 3, 16, 16), "pseudo_label": torch.tensor([0, 1, 0, 1])}, 0)
    assert torch.isfinite(loss)
    assert seen == {"rotation": "none", "exposure": 0.3, "white_balance": 0.1,
                    "channel_mean": [0.3, 0.25, 0.2], "channel_std": [0.1, 0.08, 0.05]}


def test_bad_augmentation_settings_are_refused_with_the_reason():
    with pytest.raises(ValueError, match=r"rotation must be one of none, quarter, any, got 'half'"):
        augment_ground(torch.rand(2, 3, 8, 8), "half")
    with pytest.raises(ValueError, match=r"expected a batch of images \(N, C, H, W\), got shape \(3, 8, 8\)"):
        augment_ground(torch.rand(3, 8, 8), "any")
    with pytest.raises(ValueError, match=r"rotation 'quarter' needs square images, got 8x6"):
        augment_ground(torch.rand(2, 3, 8, 6), "quarter")
    with pytest.raises(ValueError, match=r"rotation must be one of none, quarter, any, got True"):
        TerrainClassifier(2, backbone="resnet18", rotation=True)


def test_random_quarter_turns_turn_each_image_exactly_and_a_vae_trains_on_them_only(monkeypatch):
    """Each image comes out as one of its four exact quarter turns, all four drawn over a batch; a batch that is
    not square is refused by name. The visual VAE with image_turns reads turned images in training only (in eval
    mode, validation and encoding, it reads them as they are), and draws the turns from a generator of its own:
    the global stream, which the audio VAE's noise and the batch order draw from, is as without the option."""
    import terrain.models.vae as vae
    from terrain.models import AudioVisualVAE, VisualVAE
    from terrain.models.components import random_quarter_turns

    torch.manual_seed(0)
    images = torch.rand(64, 3, 8, 8)
    turned = random_quarter_turns(images)
    ks = [next(k for k in range(4) if torch.equal(t, torch.rot90(x, k, (1, 2)))) for x, t in zip(images, turned)]
    assert set(ks) == {0, 1, 2, 3}
    with pytest.raises(ValueError, match=r"quarter turns need a batch of square images \(N, C, H, H\), got shape "
                                         r"\(2, 3, 8, 6\)"):
        random_quarter_turns(torch.rand(2, 3, 8, 6))

    calls = []

    def spy(x, generator):  # one quarter turn, recorded
        calls.append(generator)
        return torch.rot90(x, 1, (2, 3))

    monkeypatch.setattr(vae, "random_quarter_turns", spy)
    net = {"visual": {"image_size": 16, "channels": [4, 8]}}
    batch = {"mfcc": torch.rand(8, 26), "image": torch.rand(8, 3, 16, 16)}
    plain, turning = AudioVisualVAE(**net), AudioVisualVAE(**net, image_turns=True)
    turning.load_state_dict(plain.state_dict())

    def loss(model, data, mode):
        model.train(mode == "train")
        torch.manual_seed(1)  # the reparameterisation draws: the same draws for both
        out = model.losses(data)["visual_recon"]
        return out, torch.rand(1)  # and where the global stream stands afterwards

    assert torch.equal(loss(turning, batch, "eval")[0], loss(plain, batch, "eval")[0]) and not calls
    on_turned = loss(plain, {**batch, "image": torch.rot90(batch["image"], 1, (2, 3))}, "train")
    assert all(torch.equal(a, b) for a, b in zip(loss(turning, batch, "train"), on_turned))
    assert len(calls) == 1 and isinstance(calls[0], torch.Generator)
    monkeypatch.undo()  # the real turns: the global stream stands where it does without them
    assert torch.equal(loss(turning, batch, "train")[1], loss(plain, batch, "train")[1])
    assert VisualVAE(image_size=16, channels=[4, 8], image_turns=True).image_turns  # the visual-only VAE takes it


def test_image_turns_resume_where_the_checkpoint_left_them(tmp_path):
    """A fit resumed from a checkpoint draws the turns an uninterrupted fit draws next: the generator's state is
    saved with the checkpoint and read back by the safe load (weights_only). Without it the resumed fit would be
    re-seeded and repeat the first epochs' turns."""
    from terrain.models import AudioVisualVAE

    net = {"visual": {"image_size": 16, "channels": [4, 8]}}
    images = torch.rand(32, 3, 16, 16)
    torch.manual_seed(3)
    first = AudioVisualVAE(**net, image_turns=True)
    first._turned(images)  # the epochs before the checkpoint
    ckpt = {}
    first.on_save_checkpoint(ckpt)
    torch.save(ckpt, tmp_path / "last.ckpt")
    uninterrupted = [first._turned(images) for _ in range(2)]

    torch.manual_seed(3)  # a resumed process seeds as the first one did
    resumed = AudioVisualVAE(**net, image_turns=True)
    resumed.on_load_checkpoint(torch.load(tmp_path / "last.ckpt", weights_only=True))
    assert all(torch.equal(a, b) for a, b in zip(uninterrupted, [resumed._turned(images) for _ in range(2)]))
    torch.manual_seed(3)
    reseeded = AudioVisualVAE(**net, image_turns=True)  # what a resume did before: the first turns again
    assert not torch.equal(reseeded._turned(images), uninterrupted[0])
    plain = {}
    AudioVisualVAE(**net).on_save_checkpoint(plain)
    assert plain == {}  # nothing is added without the option


@pytest.mark.filterwarnings("ignore:You defined a `validation_step` but have no `val_dataloader`")  # train only
def test_a_resumed_fit_with_image_turns_trains_as_an_uninterrupted_one(tmp_path):
    """Through Lightning's own resume (fit from the epoch checkpoint, loaded with weights_only): three epochs
    straight and two plus a resumed third end with the same turns' generator and the same weights. Lightning
    calls the module's checkpoint hooks; were they not called (or overridden without them), the resumed epoch
    would draw the first epoch's turns again."""
    import lightning as L
    from torch.utils.data import DataLoader, Dataset

    from terrain.callbacks.checkpoint import EpochCheckpoint
    from terrain.models import VisualVAE

    class Frames(Dataset):
        x = torch.rand(24, 3, 16, 16, generator=torch.Generator().manual_seed(0))

        def __len__(self):
            return len(self.x)

        def __getitem__(self, i):
            return {"image": self.x[i], "index": torch.tensor(i)}

    def fit(epochs, ckpt, resume):
        L.seed_everything(0, verbose=False)
        model = VisualVAE(image_size=16, channels=[4, 8], image_turns=True)
        trainer = L.Trainer(max_epochs=epochs, callbacks=[EpochCheckpoint(ckpt)], logger=False,
                            enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                            accelerator="cpu", devices=1)
        trainer.fit(model, DataLoader(Frames(), batch_size=8, shuffle=True),
                    ckpt_path=str(ckpt) if resume else None, weights_only=True)
        return model

    straight = fit(3, tmp_path / "a.ckpt", resume=False)
    fit(2, tmp_path / "b.ckpt", resume=False)
    resumed = fit(3, tmp_path / "b.ckpt", resume=True)
    assert torch.equal(straight._generator().get_state(), resumed._generator().get_state())
    assert all(torch.equal(p, q) for p, q in zip(straight.state_dict().values(), resumed.state_dict().values()))
