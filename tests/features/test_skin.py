import cv2
import numpy as np
import pytest

from plugins.features.skin import (
    PRIOR_CRCB,
    PRIOR_POLAR_COVARIANCE,
    PRIOR_POLAR_MEAN,
    CrCbGaussian,
    Skin,
    crcb_likelihood,
    face_skin_mask,
    fit_crcb_gaussian,
    fit_hs_histogram,
    fit_polar_gaussian,
    hs_likelihood,
    polar_likelihood,
    skin_blobs,
)
from plugins.messages import Frame
from plugins.messages.features import Face, Faces
from workbench import Context

SKIN_BGR = (128, 163, 222)  # the renderer's skin, RGB (0.87, 0.64, 0.50)


def scene() -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """A grey-blue room with a skin-coloured face (box returned) and a skin disc (a hand)."""
    image = np.full((120, 160, 3), (150, 140, 130), np.uint8)
    image[:, 100:] = (60, 120, 40)  # a green wall: not skin
    face_box = (20.0, 20.0, 30.0, 30.0)
    cv2.ellipse(image, (35, 35), (13, 14), 0, 0, 360, SKIN_BGR, -1)
    cv2.circle(image, (70, 90), 7, tuple(int(0.7 * c) for c in SKIN_BGR), -1)  # a shaded hand
    return image, face_box


@pytest.mark.parametrize("model", ["gaussian_polar", "gaussian_crcb", "histogram_hs"])
def test_model_fitted_to_the_face_finds_the_hand_disc_and_nothing_else(model):
    image, box = scene()
    mask = face_skin_mask(image.shape[:2], box)
    if model == "gaussian_polar":
        likelihood = polar_likelihood(image, fit_polar_gaussian(image, mask))
    elif model == "gaussian_crcb":
        likelihood = crcb_likelihood(image, fit_crcb_gaussian(image, mask))
    else:
        likelihood = hs_likelihood(image, fit_hs_histogram(image, mask))
    assert likelihood[35, 35] > 0.9 and likelihood[90, 70] > 0.5
    assert likelihood[5, 5] < 0.05 and likelihood[60, 130] < 0.05
    blobs = skin_blobs(likelihood, 0.35, 4, exclude_box=box)
    assert len(blobs) == 1
    assert blobs[0].x == pytest.approx(70, abs=0.5) and blobs[0].y == pytest.approx(90, abs=0.5)
    assert blobs[0].area == pytest.approx(np.pi * 7**2, rel=0.15)


def test_elongated_blob_ends_lie_at_the_rod_ends():
    likelihood = np.zeros((50, 80), np.float32)
    cv2.line(likelihood, (10, 25), (60, 25), 1.0, 3)
    (blob,) = skin_blobs(likelihood, 0.5, 4)
    ends = sorted(blob.ends)
    assert ends[0][0] == pytest.approx(10, abs=1.5) and ends[1][0] == pytest.approx(60, abs=1.5)
    assert ends[0][1] == pytest.approx(25, abs=0.5)
    assert blob.box == (8, 23, 55, 5)


def bgr(ycrcb: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(int(v) for v in cv2.cvtColor(np.uint8([[ycrcb]]), cv2.COLOR_YCrCb2BGR)[0, 0])


def test_polar_model_of_a_dark_face_finds_shaded_and_lit_hands():
    # YCrCb of tfjs-models' pose_1: the face in shadow, a hand hanging in deeper shade, a raised hand
    # lit brighter than the face and only 0.6× as saturated, the black trousers, the grey jacket.
    face, hanging, raised = (35, 156, 115), (13, 138, 124), (65, 158, 111)
    trousers, jacket = (14, 129, 128), (90, 127, 131)
    image = np.full((60, 100, 3), bgr(jacket), np.uint8)
    image[10:40, 10:40] = bgr(face)
    image[10:20, 50:60], image[30:40, 50:60], image[45:55, 50:60] = bgr(hanging), bgr(raised), bgr(trousers)
    model = fit_polar_gaussian(image, face_skin_mask(image.shape[:2], (10, 10, 30, 30)))
    likelihood = polar_likelihood(image, model)
    assert likelihood[25, 25] > 0.9
    assert likelihood[15, 55] > 0.3 and likelihood[35, 55] > 0.3
    assert likelihood[50, 55] < 0.01 and likelihood[5, 80] < 0.01


def test_polar_prior_scores_light_rendered_and_dark_skin():
    prior = CrCbGaussian(PRIOR_POLAR_MEAN, PRIOR_POLAR_COVARIANCE)
    # asl_hand's forearm, the renderer's skin, pose_1's raised hand; a blue wall and a beige floor.
    skins = [(195, 147, 122), bgr_to_ycrcb((128, 163, 222)), (65, 158, 111)]
    others = [(195, 107, 146), (190, 130, 124)]
    image = np.uint8([[bgr(c) for c in skins + others]])
    likelihood = polar_likelihood(image, prior)[0]
    assert (likelihood[: len(skins)] > 0.3).all() and (likelihood[len(skins) :] < 0.05).all()


def bgr_to_ycrcb(colour: tuple[int, int, int]) -> tuple[int, int, int]:
    return tuple(int(v) for v in cv2.cvtColor(np.uint8([[colour]]), cv2.COLOR_BGR2YCrCb)[0, 0])


def test_node_adapts_to_the_face_and_excludes_it_from_blobs():
    image, (x, y, w, h) = scene()
    node = Skin(Skin.Params(), Context(node_id="skin"))
    out = node.process(0, image=Frame(image=image), faces=Faces(faces=[Face(x=x, y=y, w=w, h=h)]))
    assert out["skin"].score.shape == image.shape[:2]
    assert [(round(b.x), round(b.y)) for b in out["blobs"].blobs] == [(70, 90)]


def per_pixel_crcb_likelihood(image: np.ndarray, model: CrCbGaussian, min_luma: float = 30.0) -> np.ndarray:
    """The likelihood of :func:`crcb_likelihood` computed pixel by pixel in float32, without the chroma table."""
    ycrcb = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb).astype(np.float32)
    luma = ycrcb[..., 0]
    scale = np.float32(100.0) / np.maximum(luma, max(min_luma, 1.0))
    chroma = (ycrcb[..., 1:] - np.float32(128.0)) * scale[..., None]
    dcr, dcb = chroma[..., 0] - np.float32(model.mean[0]), chroma[..., 1] - np.float32(model.mean[1])
    p = model.precision.astype(np.float32)
    likelihood = np.exp(-0.5 * (p[0, 0] * dcr * dcr + 2 * p[0, 1] * dcr * dcb + p[1, 1] * dcb * dcb))
    likelihood[luma < min_luma] = 0.0
    return likelihood


def test_crcb_likelihood_from_the_chroma_table_is_the_per_pixel_formula_bit_for_bit():
    rng = np.random.default_rng(1)
    # Noise reaches every luma; skin tones, a fifth darkened under the luma floor, reach the
    # likelihood's peak; the face tracker passes a strided window of the frame.
    noise = rng.integers(0, 256, (512, 512, 3), dtype=np.uint8)
    skin_tones = np.clip(rng.normal((128, 163, 222), 40, (64, 256, 3)), 0, 255).astype(np.uint8)
    skin_tones = np.where(rng.random((64, 256, 1)) < 0.2, skin_tones // 6, skin_tones)
    for image in (noise, noise[5:80, 3:120], skin_tones):
        for min_luma in (30.0, 10.0):
            fast, straight = crcb_likelihood(image, PRIOR_CRCB, min_luma), per_pixel_crcb_likelihood(image, PRIOR_CRCB, min_luma)
            assert fast.dtype == straight.dtype == np.float32
            assert np.array_equal(fast, straight)
    assert (crcb_likelihood(skin_tones, PRIOR_CRCB) >= 0.5).any()
