"""Skin colour (Gao & Shi, paper 000, §4.1.1): a colour model fitted to the face, scoring every pixel.

Two models, A/B-able through ``features.skin``'s ``model`` param:

- ``gaussian_crcb``: a 2D Gaussian over the chroma (Cr, Cb) of YCrCb divided by the luma Y; the
  likelihood of a pixel is exp(−½ d²), d its Mahalanobis distance to the face's mean. Under
  multiplicative shading Cr − 128 and Cb − 128 scale with Y, so the ratio lets a shaded hand score
  like the lit face.
- ``histogram_hs``: a hue–saturation histogram of the face pixels (HSV), back-projected on the image
  (Swain & Ballard's colour indexing); hue is invariant to multiplicative shading, which suits the
  rendered figures whose skin is one albedo under Lambertian light.

Until a face has been seen, a generic skin prior (the Cr/Cb box of Chai & Ngan 1999) stands in.
"""

from __future__ import annotations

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

MIN_CHROMA_VARIANCE = 4.0
"""Floor of each normalised-chroma variance: a flat-shaded face would otherwise give a degenerate
Gaussian that rejects the hands' slight chroma shift."""


def normalised_chroma(image: np.ndarray, min_luma: float) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel ``100 · (Cr − 128, Cb − 128) / Y`` (H×W×2 float32) and the luma Y (H×W)."""
    ycrcb = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb).astype(np.float32)
    luma = ycrcb[..., 0]
    scale = np.float32(CHROMA_SCALE) / np.maximum(luma, max(min_luma, 1.0))
    return (ycrcb[..., 1:] - np.float32(128.0)) * scale[..., None], luma


@dataclass(frozen=True)
class CrCbGaussian:
    """A Gaussian skin model over (Cr, Cb)."""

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


def fit_crcb_gaussian(image: np.ndarray, mask: np.ndarray, min_luma: float = 30.0) -> CrCbGaussian | None:
    """Fit the chroma Gaussian to the masked pixels of a BGR image, rejecting chroma outliers.

    Pixels darker than ``min_luma`` (eyes, nostrils, shadow) carry no reliable chroma and are left
    out; the fit is then repeated on the pixels within 2.5 σ of the first fit (eyes, lips, hair
    strands). Returns None with fewer than 8 usable pixels.
    """
    all_chroma, luma = normalised_chroma(image, min_luma)
    chosen = (mask.reshape(-1) > 0) & (luma.reshape(-1) >= min_luma)
    chroma = all_chroma.reshape(-1, 2)[chosen].astype(np.float64)
    if len(chroma) < 8:
        return None
    for _ in range(2):
        mean = chroma.mean(axis=0)
        covariance = np.cov(chroma, rowvar=False) + np.eye(2) * MIN_CHROMA_VARIANCE
        d2 = np.einsum("ni,ij,nj->n", chroma - mean, np.linalg.inv(covariance), chroma - mean)
        inliers = chroma[d2 < 2.5**2]
        if len(inliers) < 8:
            break
        chroma = inliers
    return CrCbGaussian(chroma.mean(axis=0), np.cov(chroma, rowvar=False) + np.eye(2) * MIN_CHROMA_VARIANCE)


def crcb_likelihood(image: np.ndarray, model: CrCbGaussian, min_luma: float = 30.0) -> np.ndarray:
    """Per-pixel skin likelihood exp(−½ d²) under the chroma Gaussian, in [0, 1] (H×W float32).

    Pixels darker than ``min_luma`` score 0: their chroma is quantisation noise.
    """
    chroma, luma = normalised_chroma(image, min_luma)
    dcr = chroma[..., 0] - np.float32(model.mean[0])
    dcb = chroma[..., 1] - np.float32(model.mean[1])
    p = model.precision.astype(np.float32)
    d2 = p[0, 0] * dcr * dcr + 2 * p[0, 1] * dcr * dcb + p[1, 1] * dcb * dcb
    likelihood = np.exp(-0.5 * d2)
    likelihood[luma < min_luma] = 0.0
    return likelihood.astype(np.float32)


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
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(skin, connectivity=8)
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_area) + 1
    if len(keep) == 0:
        return []
    ys, xs = np.nonzero(labels)
    ids = labels[ys, xs]
    area = np.bincount(ids, minlength=count).astype(np.float64)
    safe = np.maximum(area, 1)
    mx, my = centroids[:, 0], centroids[:, 1]
    dx, dy = xs - mx[ids], ys - my[ids]
    sxx = np.bincount(ids, dx * dx, count) / safe
    syy = np.bincount(ids, dy * dy, count) / safe
    sxy = np.bincount(ids, dx * dy, count) / safe
    mean_score = np.bincount(ids, likelihood[ys, xs], count) / safe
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
            box=tuple(float(v) for v in stats[i, :4]),  # type: ignore[arg-type]
            ends=((float(mx[i] - ex[i]), float(my[i] - ey[i])), (float(mx[i] + ex[i]), float(my[i] + ey[i]))),
            score=float(mean_score[i]),
        )
        for i in keep
    ]
    return sorted(blobs, key=lambda blob: -blob.area)


class SkinParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    model: Literal["gaussian_crcb", "histogram_hs"] = Field(
        "gaussian_crcb", description="colour model fitted to the face (see the module docstring)"
    )
    adapt_rate: float = Field(0.3, ge=0.0, le=1.0, description="how far each detected face moves the model")
    threshold: float = Field(0.15, ge=0.0, le=1.0, description="likelihood at which a pixel is skin")
    min_area: float = Field(4.0, ge=1.0, description="least blob area, pixels")
    min_area_of_face: float = Field(0.04, ge=0.0, description="least blob area as a share of the face's")
    min_luma: float = Field(30.0, ge=0.0, description="darker pixels are never skin")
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
        self.gaussian = CrCbGaussian(PRIOR_CRCB_MEAN, PRIOR_CRCB_COVARIANCE)
        self.histogram = prior_hs_histogram()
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
        if p.model == "gaussian_crcb":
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
        if p.model == "gaussian_crcb":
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
