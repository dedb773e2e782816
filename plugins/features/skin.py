"""Skin colour (Gao & Shi, paper 000, §4.1.1): a colour model fitted to the face, scoring every pixel.

Three models, A/B-able through ``features.skin``'s ``model`` param:

- ``gaussian_polar`` (default): a 2D Gaussian over the chroma in polar form, the hue angle
  atan2(Cb − 128, Cr − 128) and the log saturation log(|(Cr − 128, Cb − 128)| / Y). Skin of every
  tone lies on a narrow band of hue; its saturation is what shading, gamma and video coding bend
  (on the dark skin of tfjs-models' pose_1 the chroma/luma ratio of a lit hand is 0.6× the face's),
  and on a log scale that is under one standard deviation of the model rather than nearly three.
- ``gaussian_crcb``: a 2D Gaussian over the chroma (Cr, Cb) of YCrCb divided by the luma Y; the
  likelihood of a pixel is exp(−½ d²), d its Mahalanobis distance to the face's mean. Under
  multiplicative shading Cr − 128 and Cb − 128 scale with Y, so the ratio lets a shaded hand score
  like the lit face.
- ``histogram_hs``: a hue–saturation histogram of the face pixels (HSV), back-projected on the image
  (Swain & Ballard's colour indexing); hue is invariant to multiplicative shading, which suits the
  rendered figures whose skin is one albedo under Lambertian light.

Until a face has been seen, a generic skin prior stands in (for the Cartesian models, the Cr/Cb box
of Chai & Ngan 1999).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar, Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from plugins.messages import Frame, ScoreMap
from plugins.messages.features import Faces, SkinBlob, SkinBlobs
from workbench import Context, Input, Kind, Node, Output

CHROMA_SCALE = 100.0
"""Normalised chroma is 100 · (Cr − 128, Cb − 128) / Y."""

PRIOR_CRCB_MEAN = np.array([16.0, -14.0])
PRIOR_CRCB_COVARIANCE = np.array([[36.0, -15.0], [-15.0, 45.0]])
"""Generic skin in normalised chroma: about the centre of the Cr ∈ [133, 173], Cb ∈ [77, 127] box of
Chai & Ngan (1999) at mid luma, narrowed so that the prior alone finds a head on a grey scene; the
face-fitted model replaces it as soon as a face is seen."""

HS_BINS = (30, 32)
"""Hue bins over OpenCV's 0–180 hue and saturation bins over 0–256 of the H–S histogram."""

MIN_CHROMA = 3.0
"""Least chroma magnitude |(Cr − 128, Cb − 128)| at which the polar model reads a hue: below it the
8-bit quantisation of Cr and Cb turns the hue by more than ±10°, so greys and near-blacks have none."""

NO_HUE = -100.0
"""The log saturation given to pixels without a reliable hue: every polar Gaussian scores it 0."""

PRIOR_POLAR_MEAN = np.array([np.radians(-30.0), -1.4])
PRIOR_POLAR_COVARIANCE = np.diag([np.radians(14.0) ** 2, 0.9**2])
"""Generic skin in (hue rad, log saturation): hue −30° ± 14° and saturation e^(−1.4 ± 0.9) span the
light forearm of tfjs-models' asl_hand (−18°, 0.10), the renderer's skin (−41°, 0.24) and the dark
skin of pose_1 (−26°, 0.6–0.9)."""

MIN_POLAR_VARIANCE = np.array([0.04, 0.4])
"""Floor of the polar Gaussian's hue (rad²) and log-saturation variances, σ ≥ 11° and ×/÷ 1.9: the
face shows less of the body's skin than the hands do (palms and knuckles are pinker, raised hands
lit brighter than a face in shadow), and a small or misplaced face box (a skin-head guess on a
forearm) would otherwise give a model that breaks the hand into fragments."""

MIN_CHROMA_VARIANCE = 4.0
"""Floor of each normalised-chroma variance: a flat-shaded face would otherwise give a degenerate
Gaussian that rejects the hands' slight chroma shift."""


@functools.lru_cache(maxsize=8)
def chroma_table(min_luma: float) -> np.ndarray:
    """``100 · (C − 128) / max(Y, min_luma)`` of every luma Y and chroma C, by ``Y · 256 + C``
    (65536 float32), in the float32 operations of the per-pixel formula, so a gather gives its
    values bit for bit without converting and dividing every pixel."""
    luma = np.arange(256, dtype=np.float32)
    scale = np.float32(CHROMA_SCALE) / np.maximum(luma, max(min_luma, 1.0))
    return ((luma - np.float32(128.0))[None, :] * scale[:, None]).reshape(-1)


def chroma_planes(image: np.ndarray, min_luma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pixel the normalised Cr and Cb (:func:`chroma_table`, H×W float32 each) and the luma
    Y (H×W uint8)."""
    luma, cr, cb = cv2.split(cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb))
    table = chroma_table(float(min_luma))
    row = luma.astype(np.intp)
    row <<= 8
    return table.take(row | cr), table.take(row | cb), luma


def normalised_chroma(image: np.ndarray, min_luma: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel ``100 · (Cr − 128, Cb − 128) / Y`` (H×W×2 float32) and the luma Y (H×W)."""
    cr, cb, luma = chroma_planes(image, min_luma)
    return np.stack([cr, cb], axis=-1), luma


@dataclass(frozen=True)
class CrCbGaussian:
    """A Gaussian skin model over a chroma pair: normalised (Cr, Cb), or (hue, log saturation)."""

    mean: np.ndarray
    covariance: np.ndarray

    @property
    def precision(self) -> np.ndarray:
        return np.linalg.inv(self.covariance)

    def blend(self, other: CrCbGaussian, rate: float) -> CrCbGaussian:
        """This model moved a fraction ``rate`` toward ``other`` (running adaptation)."""
        return CrCbGaussian(
            (1 - rate) * self.mean + rate * other.mean,
            (1 - rate) * self.covariance + rate * other.covariance,
        )


PRIOR_CRCB = CrCbGaussian(PRIOR_CRCB_MEAN, PRIOR_CRCB_COVARIANCE)
"""The generic skin model (:data:`PRIOR_CRCB_MEAN`, :data:`PRIOR_CRCB_COVARIANCE`)."""


def polar_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lookup tables of the polar chroma, indexed by ``Cr · 256 + Cb`` and by ``Y``.

    Returns the hue angle (rad, in (−π, π]) and the log chroma magnitude of every (Cr, Cb) byte pair
    (65536 float32 each; NO_HUE below MIN_CHROMA), and log Y for every luma byte (256 float32).
    Per-pixel trigonometry and logarithms (``cv2.cartToPolar``, ``np.log``) cost ~3× the gathers.
    """
    cr, cb = np.meshgrid(np.arange(256.0) - 128, np.arange(256.0) - 128, indexing="ij")
    magnitude = np.hypot(cr, cb)
    hue = np.arctan2(cb, cr).astype(np.float32).reshape(-1)
    log_chroma = np.where(magnitude >= MIN_CHROMA, np.log(np.maximum(magnitude, 1.0)), NO_HUE)
    log_luma = np.log(np.maximum(np.arange(256.0), 1.0))
    return hue, log_chroma.astype(np.float32).reshape(-1), log_luma.astype(np.float32)


HUE_TABLE, LOG_CHROMA_TABLE, LOG_LUMA_TABLE = polar_tables()


def polar_chroma(image: np.ndarray, min_luma: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of a BGR image the hue angle and log saturation log(|(Cr − 128, Cb − 128)| / Y).

    Both H×W float32. Pixels darker than ``min_luma`` or with chroma below MIN_CHROMA have no
    reliable hue: their log saturation is within log 256 of NO_HUE, far below NO_HUE / 2.
    """
    luma, cr, cb = cv2.split(cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb))
    index = cr.astype(np.intp)
    index <<= 8
    index |= cb
    log_luma = np.where(np.arange(256) >= min_luma, LOG_LUMA_TABLE, -NO_HUE).astype(np.float32)
    log_saturation = LOG_CHROMA_TABLE.take(index)
    log_saturation -= cv2.LUT(luma, log_luma)
    return HUE_TABLE.take(index), log_saturation


def face_skin_mask(shape: tuple[int, int], box: tuple[float, float, float, float]) -> np.ndarray:
    """The pixels of a face box most likely to be skin: an ellipse over the cheeks, nose and mouth.

    The ellipse spans the central 60 % of the box width and 35–90 % of its height, which leaves out
    hair, forehead fringe, the background at the box corners and most of the eyes.
    """
    x, y, w, h = box
    mask = np.zeros(shape, np.uint8)
    centre = (int(round(x + 0.5 * w)), int(round(y + 0.62 * h)))
    axes = (max(1, int(round(0.30 * w))), max(1, int(round(0.28 * h))))
    cv2.ellipse(mask, centre, axes, 0, 0, 360, 1, -1)
    return mask


def robust_gaussian(samples: np.ndarray, min_variance: np.ndarray | float) -> CrCbGaussian | None:
    """A 2D Gaussian fitted to N×2 samples, refitted twice on those within 2.5 σ (eyes, lips, hair).

    ``min_variance`` is added to the covariance's diagonal. Returns None with fewer than 8 samples.
    """
    chroma = samples.astype(np.float64)
    if len(chroma) < 8:
        return None
    floor = np.diag(np.broadcast_to(np.asarray(min_variance, np.float64), (2,)))

    def moments(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        mean = x.mean(axis=0)
        centred = x - mean
        return mean, centred, centred.T @ centred / (len(x) - 1) + floor

    mean, centred, covariance = moments(chroma)
    for _ in range(2):
        inliers = chroma[((centred @ np.linalg.inv(covariance)) * centred).sum(axis=1) < 2.5**2]
        if len(inliers) < 8:
            break
        chroma = inliers
        mean, centred, covariance = moments(chroma)
    return CrCbGaussian(mean, covariance)


def fit_crcb_gaussian(image: np.ndarray, mask: np.ndarray, min_luma: float = 30.0) -> CrCbGaussian | None:
    """Fit the normalised-chroma Gaussian to the masked pixels of a BGR image, robustly.

    Pixels darker than ``min_luma`` (eyes, nostrils, shadow) carry no reliable chroma and are left
    out. Returns None with fewer than 8 usable pixels.
    """
    all_chroma, luma = normalised_chroma(image, min_luma)
    chosen = (mask.reshape(-1) > 0) & (luma.reshape(-1) >= min_luma)
    return robust_gaussian(all_chroma.reshape(-1, 2)[chosen], MIN_CHROMA_VARIANCE)


def fit_polar_gaussian(image: np.ndarray, mask: np.ndarray, min_luma: float = 10.0) -> CrCbGaussian | None:
    """Fit the (hue, log saturation) Gaussian to the masked pixels of a BGR image that have a hue.

    Variances are floored at MIN_POLAR_VARIANCE. Returns None with fewer than 8 usable pixels.
    """
    hue, log_saturation = polar_chroma(image, min_luma)
    chosen = (mask > 0) & (log_saturation > 0.5 * NO_HUE)
    return robust_gaussian(np.stack([hue[chosen], log_saturation[chosen]], axis=-1), MIN_POLAR_VARIANCE)


def polar_likelihood(image: np.ndarray, model: CrCbGaussian, min_luma: float = 10.0) -> np.ndarray:
    """Per-pixel skin likelihood exp(−½ d²) under the (hue, log saturation) Gaussian (H×W float32).

    The hue difference is not wrapped: skin hues lie near −0.5 rad, so a difference beyond π (which
    wrapping would shorten) belongs to a colour far from skin either way. Pixels without a hue get
    their NO_HUE log saturation, so score 0.
    """
    hue, log_saturation = polar_chroma(image, min_luma)
    hue -= np.float32(model.mean[0])
    log_saturation -= np.float32(model.mean[1])
    # d² = |W (dh, ds)|² with W the upper Cholesky factor of the precision; in place, as this runs
    # over every pixel of every frame.
    w = np.linalg.cholesky(model.precision).T.astype(np.float32)
    d = hue * w[0, 0]
    d += log_saturation * w[0, 1]
    log_saturation *= w[1, 1]
    d *= d
    log_saturation *= log_saturation
    d += log_saturation
    d *= np.float32(-0.5)
    return np.exp(d, out=d)


def crcb_likelihood(image: np.ndarray, model: CrCbGaussian, min_luma: float = 30.0) -> np.ndarray:
    """Per-pixel skin likelihood exp(−½ d²) under the chroma Gaussian, in [0, 1] (H×W float32).

    Pixels darker than ``min_luma`` score 0: their chroma is quantisation noise.
    """
    cr, cb, luma = chroma_planes(image, min_luma)
    dcr = cr - np.float32(model.mean[0])
    dcb = cb - np.float32(model.mean[1])
    p = model.precision.astype(np.float32)
    d2 = p[0, 0] * dcr * dcr + 2 * p[0, 1] * dcr * dcb + p[1, 1] * dcb * dcb
    likelihood = np.exp(-0.5 * d2)
    likelihood[luma < min_luma] = 0.0
    return likelihood


def fit_hs_histogram(image: np.ndarray, mask: np.ndarray, min_value: float = 30.0) -> np.ndarray | None:
    """Hue–saturation histogram of the masked pixels of a BGR image, scaled so its peak is 1.

    The histogram is smoothed by one bin so that a small face does not leave holes between the
    hue/saturation bins that its pixels happen to hit. Returns None with fewer than 8 usable pixels.
    """
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    chosen = ((mask > 0) & (hsv[..., 2] >= min_value)).astype(np.uint8)
    if int(chosen.sum()) < 8:
        return None
    histogram = cv2.calcHist([hsv], [0, 1], chosen, list(HS_BINS), [0, 180, 0, 256])
    histogram = cv2.GaussianBlur(histogram, (3, 3), 0)
    return (histogram / max(float(histogram.max()), 1e-12)).astype(np.float32)


def hs_likelihood(image: np.ndarray, histogram: np.ndarray, min_value: float = 30.0) -> np.ndarray:
    """Back-projection of a peak-normalised H–S histogram: per-pixel skin likelihood in [0, 1]."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    h = (hsv[..., 0].astype(np.int32) * HS_BINS[0]) // 180
    s = (hsv[..., 1].astype(np.int32) * HS_BINS[1]) // 256
    likelihood = histogram[np.minimum(h, HS_BINS[0] - 1), np.minimum(s, HS_BINS[1] - 1)]
    likelihood = np.where(hsv[..., 2] >= min_value, likelihood, 0.0)
    return likelihood.astype(np.float32)


def prior_hs_histogram() -> np.ndarray:
    """The H–S histogram of the chroma prior, for the histogram model before any face is seen.

    Colours are sampled over a grid of luma and normalised chroma, weighted by the prior, and
    histogrammed in H–S with each bin keeping its largest weight.
    """
    luma, cr, cb = np.meshgrid(
        np.linspace(60, 220, 9), np.linspace(-40, 60, 101), np.linspace(-60, 40, 101), indexing="ij"
    )
    diff = np.stack([cr - PRIOR_CRCB_MEAN[0], cb - PRIOR_CRCB_MEAN[1]], axis=-1)
    d2 = np.einsum("...i,ij,...j->...", diff, np.linalg.inv(PRIOR_CRCB_COVARIANCE), diff)
    ycrcb = np.stack([luma, 128 + cr * luma / CHROMA_SCALE, 128 + cb * luma / CHROMA_SCALE], axis=-1)
    bgr = cv2.cvtColor(np.clip(ycrcb, 0, 255).astype(np.uint8).reshape(1, -1, 3), cv2.COLOR_YCrCb2BGR)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV).reshape(-1, 3)
    h = (hsv[:, 0].astype(np.int32) * HS_BINS[0]) // 180
    s = (hsv[:, 1].astype(np.int32) * HS_BINS[1]) // 256
    histogram = np.zeros(HS_BINS, np.float32)
    np.maximum.at(histogram, (h, s), np.exp(-0.5 * d2).astype(np.float32).reshape(-1))
    return histogram / histogram.max()


def skin_blobs(
    likelihood: np.ndarray,
    threshold: float,
    min_area: float,
    exclude_box: tuple[float, float, float, float] | None = None,
) -> list[SkinBlob]:
    """Connected skin regions of ``likelihood ≥ threshold`` (8-connected), largest first.

    Pixels inside ``exclude_box`` (the face, ``x, y, w, h``) are removed first, so that hands stay
    candidates even when they touch the face. Per blob, the centroid, area, bounding box, mean
    likelihood, and the two ends of its principal axis — a rod of length L has variance L²/12 along
    its axis, so the ends lie ±√(3 λ₁) from the centroid, λ₁ the larger eigenvalue of the blob's
    second moments — all computed for every blob at once with ``np.bincount``.
    """
    skin = (likelihood >= threshold).astype(np.uint8)
    if exclude_box is not None:
        x, y, w, h = (int(round(v)) for v in exclude_box)
        skin[max(0, y) : max(0, y + h), max(0, x) : max(0, x + w)] = 0
    # Label only the bounding box of the skin pixels: over a whole frame the statistics pass of the
    # labelling costs ~0.5 ms, mostly in rows without skin.
    x0, y0, width, height = cv2.boundingRect(skin)
    if width == 0 or height == 0:
        return []
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(
        skin[y0 : y0 + height, x0 : x0 + width], connectivity=8
    )
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_area) + 1
    if len(keep) == 0:
        return []
    ys, xs = np.nonzero(labels)
    ids = labels[ys, xs]
    area = np.bincount(ids, minlength=count).astype(np.float64)
    safe = np.maximum(area, 1)
    dx, dy = xs - centroids[ids, 0], ys - centroids[ids, 1]
    mx, my = centroids[:, 0] + x0, centroids[:, 1] + y0
    sxx = np.bincount(ids, dx * dx, count) / safe
    syy = np.bincount(ids, dy * dy, count) / safe
    sxy = np.bincount(ids, dx * dy, count) / safe
    mean_score = np.bincount(ids, likelihood[ys + y0, xs + x0], count) / safe
    # Larger eigenvalue and its eigenvector of [[sxx, sxy], [sxy, syy]], in closed form.
    half_trace = 0.5 * (sxx + syy)
    spread = np.sqrt(np.maximum(half_trace**2 - (sxx * syy - sxy**2), 0.0))
    major = half_trace + spread
    angle = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    half_length = np.sqrt(3.0 * major)
    ex, ey = half_length * np.cos(angle), half_length * np.sin(angle)
    blobs = [
        SkinBlob(
            x=float(mx[i]), y=float(my[i]), area=float(area[i]),
            box=(float(stats[i, 0] + x0), float(stats[i, 1] + y0), float(stats[i, 2]), float(stats[i, 3])),
            ends=((float(mx[i] - ex[i]), float(my[i] - ey[i])), (float(mx[i] + ex[i]), float(my[i] + ey[i]))),
            score=float(mean_score[i]),
        )
        for i in keep
    ]
    return sorted(blobs, key=lambda blob: -blob.area)


class SkinParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: Literal["gaussian_polar", "gaussian_crcb", "histogram_hs"] = Field(
        "gaussian_polar", description="colour model fitted to the face (see the module docstring)"
    )
    adapt_rate: float = Field(0.3, ge=0.0, le=1.0, description="how far each detected face moves the model")
    threshold: float = Field(0.15, ge=0.0, le=1.0, description="likelihood at which a pixel is skin")
    min_area: float = Field(4.0, ge=1.0, description="least blob area, pixels")
    min_area_of_face: float = Field(0.04, ge=0.0, description="least blob area as a share of the face's")
    min_luma: float = Field(
        10.0, ge=0.0, description="darker pixels are never skin (pose_1's hands hang at Y ≈ 10–15)"
    )
    face_margin: float = Field(0.1, ge=0.0, description="face box grown by this share before exclusion")


class Skin(Node):
    """A skin-colour model fitted to the tracked face, a per-pixel skin likelihood, and skin blobs."""

    name = "features.skin"
    kind = Kind.STREAM
    inputs = {"image": Input(Frame), "faces": Input(Faces)}
    outputs = {
        "skin": Output(ScoreMap, doc="per-pixel skin likelihood in [0, 1]"),
        "blobs": Output(SkinBlobs, doc="skin-coloured regions outside the face, largest first"),
    }
    Params: ClassVar[type[BaseModel]] = SkinParams
    doc = "Skin colour from the face region (paper 000, §4.1.1): likelihood map and blobs."

    def __init__(self, params: SkinParams, context: Context) -> None:
        super().__init__(params, context)
        self.polar = CrCbGaussian(PRIOR_POLAR_MEAN, PRIOR_POLAR_COVARIANCE)
        self.gaussian = PRIOR_CRCB
        # Building the H–S prior costs as much as a dozen frames: made only for the model that reads it.
        self.histogram = prior_hs_histogram() if params.model == "histogram_hs" else None
        self.fitted = False

    def _adapt(self, image: np.ndarray, box: tuple[float, float, float, float]) -> None:
        p = self.params
        # The first face replaces the prior outright; later ones adapt the model gradually.
        rate = p.adapt_rate if self.fitted else 1.0
        # Fit on the face's own pixels: converting the whole frame would cost ~50× as much.
        height, width = image.shape[:2]
        x0, y0 = int(max(0, np.floor(box[0]))), int(max(0, np.floor(box[1])))
        x1, y1 = int(min(width, np.ceil(box[0] + box[2]))), int(min(height, np.ceil(box[1] + box[3])))
        if x1 - x0 < 2 or y1 - y0 < 2:
            return
        patch = np.ascontiguousarray(image[y0:y1, x0:x1])
        mask = face_skin_mask(patch.shape[:2], (box[0] - x0, box[1] - y0, box[2], box[3]))
        if p.model == "gaussian_polar":
            fitted = fit_polar_gaussian(patch, mask, p.min_luma)
            if fitted is not None:
                self.polar, self.fitted = self.polar.blend(fitted, rate), True
        elif p.model == "gaussian_crcb":
            fitted = fit_crcb_gaussian(patch, mask, p.min_luma)
            if fitted is not None:
                self.gaussian, self.fitted = self.gaussian.blend(fitted, rate), True
        else:
            histogram = fit_hs_histogram(patch, mask, p.min_luma)
            if histogram is not None:
                blended = (1 - rate) * self.histogram + rate * histogram
                self.histogram, self.fitted = blended / blended.max(), True

    def process(self, frame: int, image: Frame, faces: Faces) -> dict[str, ScoreMap | SkinBlobs]:
        p = self.params
        face = faces.faces[0] if faces.faces else None
        if face is not None and not face.tracked:
            self._adapt(image.image, (face.x, face.y, face.w, face.h))
        if p.model == "gaussian_polar":
            likelihood = polar_likelihood(image.image, self.polar, p.min_luma)
        elif p.model == "gaussian_crcb":
            likelihood = crcb_likelihood(image.image, self.gaussian, p.min_luma)
        else:
            likelihood = hs_likelihood(image.image, self.histogram, p.min_luma)
        exclude = None
        min_area = p.min_area
        if face is not None:
            m = p.face_margin
            exclude = (face.x - m * face.w, face.y - m * face.h, face.w * (1 + 2 * m), face.h * (1 + 2 * m))
            min_area = max(min_area, p.min_area_of_face * face.w * face.h)
        blobs = skin_blobs(likelihood, p.threshold, min_area, exclude)
        return {"skin": ScoreMap(score=likelihood), "blobs": SkinBlobs(blobs=blobs)}
