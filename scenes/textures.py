"""Procedural surface textures: pure functions from a seeded generator to HxWx3 uint8 RGB images.

Nothing here is downloaded: plaster, wood planks, carpet, tiles, concrete, ceiling tiles, fabric,
cardboard and posters are drawn with numpy and OpenCV from the `rng` passed in, so one seed gives the
same images bit for bit. `density` is the scene's texture_density knob in [0, 4] (1 = default): it
scales how much fine detail (speckle, grain, stains) a surface carries; 0 leaves nearly flat colours.

Why detail matters: ORB finds corners (FAST) where intensity changes sharply in two directions; plain
plaster and flat colours give none, so the amount of detail here sets how trackable a scene is.
"""

from __future__ import annotations

import cv2
import numpy as np

Image = np.ndarray  # HxWx3 uint8 RGB


def _value_noise(rng: np.random.Generator, size: int, cells: int) -> np.ndarray:
    """Smooth noise in [0, 1] of shape (size, size): a random cells x cells grid, bicubic upsampled."""
    grid = rng.random((cells + 3, cells + 3)).astype(np.float32)
    big = cv2.resize(grid, (size + 3 * size // cells, size + 3 * size // cells), interpolation=cv2.INTER_CUBIC)
    off = size // cells
    return np.clip(big[off : off + size, off : off + size], 0.0, 1.0)


def _fractal(rng: np.random.Generator, size: int, octaves=(4, 16, 64, 128)) -> np.ndarray:
    """Multi-octave noise, zero mean, roughly unit amplitude; finer octaves weigh less."""
    out = np.zeros((size, size), np.float32)
    for i, c in enumerate(octaves):
        out += (_value_noise(rng, size, c) - 0.5) * (0.6**i)
    return out / 0.7


def _speckle(rng: np.random.Generator, img: np.ndarray, count: int, radius_px: tuple[int, int], strength: float) -> None:
    """Small dark/light blobs drawn in place: the pits and flecks real surfaces show up close."""
    h, w = img.shape[:2]
    for _ in range(count):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        r = int(rng.integers(radius_px[0], radius_px[1] + 1))
        # Additive in grey levels, so dark surfaces get marks as visible as light ones (FAST's
        # threshold is an absolute intensity step).
        delta = 255.0 * strength * (1.0 if rng.random() < 0.5 else -1.0) * (0.5 + rng.random())
        col = np.clip(img[c[1], c[0]].astype(np.float32) + delta, 0, 255)
        cv2.circle(img, c, r, tuple(float(v) for v in col), -1, lineType=cv2.LINE_8)


def _tint(gray: np.ndarray, rgb: np.ndarray) -> Image:
    """Gray field around 1.0 times a base colour (0-1 floats) -> uint8 RGB."""
    return np.clip(gray[..., None] * rgb[None, None, :] * 255.0, 0, 255).astype(np.uint8)


def random_color(rng: np.random.Generator, hue_range=(0.0, 1.0), sat=(0.1, 0.5), val=(0.5, 0.9)) -> np.ndarray:
    """One RGB colour in [0, 1] drawn in HSV ranges."""
    h = rng.uniform(*hue_range) * 179.0
    s = rng.uniform(*sat) * 255.0
    v = rng.uniform(*val) * 255.0
    hsv = np.array([[[h, s, v]]], np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32) / 255.0


def plaster(rng: np.random.Generator, density: float, size: int = 512, base: np.ndarray | None = None,
            contrast: float = 1.0) -> Image:
    """Painted plaster: broad mottling, pits and stains at several sizes, scuffs and scratches.

    Detail at several scales because walls are seen from 0.5 m (texture magnified: fine marks and
    scratch ends give corners) to 8 m (mipmapped: only marks of a few cm survive)."""
    base = random_color(rng, sat=(0.05, 0.35), val=(0.6, 0.85)) if base is None else base
    d = min(density, 4.0)
    k = (size / 512) ** 2  # counts per area of a 512 image
    gray = 1.0 + (0.05 + 0.05 * d) * _fractal(rng, size, (4, 16, 64, 256))
    img = _tint(gray, base)
    c = contrast
    _speckle(rng, img, int(150 * d * k), (1, 3), 0.2 * c)
    _speckle(rng, img, int(100 * d * k), (3, 7), 0.22 * c)
    _speckle(rng, img, int(20 * d * k), (8, 16), 0.12 * c)
    _scratches(rng, img, int(60 * d * k), (6, 30), 0.2 * c)
    return img


def _scratches(rng: np.random.Generator, img: np.ndarray, count: int, length_px: tuple[int, int], strength: float) -> None:
    """Short straight marks at random angles, drawn in place: their ends and crossings are corners."""
    h, w = img.shape[:2]
    for _ in range(count):
        x, y = float(rng.uniform(0, w)), float(rng.uniform(0, h))
        a = rng.uniform(0, np.pi)
        n = rng.uniform(*length_px)
        p0 = (int(x), int(y))
        p1 = (int(x + n * np.cos(a)), int(y + n * np.sin(a)))
        delta = 255.0 * strength * (1.0 if rng.random() < 0.4 else -1.0) * (0.5 + rng.random())
        col = np.clip(img[p0[1], p0[0]].astype(np.float32) + delta, 0, 255)
        cv2.line(img, p0, p1, tuple(float(v) for v in col), int(rng.integers(1, 4)))


def metal_panels(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Insulated steel wall panels: four vertical panels per image with dark seams, rows of bolt
    heads along the seams and scuffs: an industrial wall that still has corners."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.05, 0.3), val=(0.55, 0.8))
    img = _tint(1.0 + 0.05 * _fractal(rng, size, (4, 16, 64)), base)
    seam = tuple(float(v) for v in base * 255.0 * 0.45)
    bolt = tuple(float(v) for v in base * 255.0 * 0.3)
    pw = size // 4
    for k in range(4):
        x = k * pw
        cv2.line(img, (x, 0), (x, size - 1), seam, 4)
        for y in range(pw // 4, size, pw // 2):
            cv2.circle(img, (x + 12, y), 4, bolt, -1)
            cv2.circle(img, (x + pw - 12, y), 4, bolt, -1)
    _speckle(rng, img, int(120 * d), (3, 8), 0.35)
    return img


def wood_planks(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Floorboards: planks with their own tone, grain streaks along the plank and dark seams."""
    d = min(density, 4.0)
    base = random_color(rng, hue_range=(0.04, 0.10), sat=(0.35, 0.7), val=(0.35, 0.75))
    n_planks = 4
    pw = size // n_planks
    img = np.zeros((size, size, 3), np.uint8)
    for i in range(n_planks):
        streak = _value_noise(rng, size, 64)[:, :pw]
        # Grain: noise stretched along the plank (x) by sampling a few columns and tiling them.
        grain = cv2.resize(rng.random((size // 2, 8)).astype(np.float32), (pw, size), interpolation=cv2.INTER_LINEAR)
        tone = 1.0 + rng.uniform(-0.18, 0.18)
        g = tone * (1.0 + (0.08 + 0.08 * d) * (grain - 0.5) + 0.15 * (streak - 0.5))
        img[:, i * pw : (i + 1) * pw] = _tint(g, base)
        # Butt joints: planks end at random heights, as real floors do.
        for y in rng.integers(0, size, size=2):
            cv2.line(img, (i * pw, int(y)), ((i + 1) * pw - 1, int(y)), tuple(float(v) for v in base * 90), 2)
        cv2.line(img, (i * pw, 0), (i * pw, size - 1), tuple(float(v) for v in base * 70), 3)
    _speckle(rng, img, int(60 * d), (1, 2), 0.35)
    _speckle(rng, img, int(50 * d), (3, 6), 0.3)  # knots
    return img


def carpet(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Loop-pile carpet: strong fine fleck noise over a faint woven grid."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.2, 0.6), val=(0.35, 0.7))
    fine = rng.random((size // 2, size // 2)).astype(np.float32)
    fine = cv2.resize(fine, (size, size), interpolation=cv2.INTER_NEAREST)
    gray = 1.0 + (0.08 + 0.10 * d) * (fine - 0.5) + 0.1 * _fractal(rng, size, (8, 32))
    img = _tint(gray, base)
    accent = random_color(rng, sat=(0.3, 0.8), val=(0.3, 0.9)) * 255.0
    # Flecks in a muted accent: enough for corners, not so strong that the floor takes all of
    # ORB's 2000 features from the walls (ORB keeps the strongest corners, wherever they are).
    accent = 0.5 * accent + 0.5 * base * 255.0
    for _ in range(int(200 * d)):
        c = (int(rng.integers(0, size)), int(rng.integers(0, size)))
        cv2.circle(img, c, int(rng.integers(3, 8)), tuple(float(v) for v in accent), -1)
    _speckle(rng, img, int(100 * d), (3, 7), 0.15)
    # Carpet tiles, 4 x 4 per image, laid with alternating pile direction: a tone step at each edge.
    ts = size // 4
    for i in range(4):
        for j in range(4):
            if (i + j) % 2:
                blk = img[i * ts : (i + 1) * ts, j * ts : (j + 1) * ts].astype(np.float32)
                img[i * ts : (i + 1) * ts, j * ts : (j + 1) * ts] = np.clip(blk * 0.85, 0, 255).astype(np.uint8)
    _speckle(rng, img, int(60 * d), (8, 16), 0.15)
    # A woven motif every `step` px: coarse enough to survive mipmapping at 2-4 m.
    if d > 0:
        step = int(rng.choice([64, 128]))
        motif = tuple(float(v) for v in (base * 255.0 * rng.uniform(0.45, 0.7)))
        for y in range(step // 2, size, step):
            for x in range(step // 2, size, step):
                r = step // 4
                pts = np.array([[x, y - r], [x + r, y], [x, y + r], [x - r, y]], np.int32)
                cv2.polylines(img, [pts], True, motif, max(2, step // 24))
    return img


def tiles(rng: np.random.Generator, density: float, size: int = 512, n: int = 4) -> Image:
    """Ceramic tiles n x n per image: per-tile tone, marbling, grout lines."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.0, 0.35), val=(0.55, 0.9))
    grout = random_color(rng, sat=(0.0, 0.1), val=(0.2, 0.45)) * 255.0
    marble = _fractal(rng, size, (8, 32, 96))
    ts = size // n
    tone = 1.0 + rng.uniform(-0.12, 0.12, size=(n, n)).astype(np.float32)
    tone_img = np.kron(tone, np.ones((ts, ts), np.float32))
    img = _tint(tone_img * (1.0 + (0.04 + 0.06 * d) * marble), base)
    for k in range(n + 1):
        p = min(k * ts, size - 1)
        cv2.line(img, (0, p), (size - 1, p), tuple(float(v) for v in grout), 4)
        cv2.line(img, (p, 0), (p, size - 1), tuple(float(v) for v in grout), 4)
    _speckle(rng, img, int(60 * d), (2, 6), 0.3)
    return img


def concrete(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Industrial concrete floor: mottled grey, aggregate specks, a few hairline cracks."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.0, 0.08), val=(0.5, 0.7))
    img = _tint(1.0 + (0.08 + 0.05 * d) * _fractal(rng, size), base)
    _speckle(rng, img, int(300 * d), (1, 3), 0.35)
    _speckle(rng, img, int(220 * d), (4, 9), 0.3)
    _speckle(rng, img, int(30 * d), (12, 26), 0.2)  # patches and oil stains
    for _ in range(int(3 * d)):
        pts = np.cumsum(rng.normal(0, 12, size=(12, 2)), axis=0) + rng.integers(0, size, size=2)
        cv2.polylines(img, [pts.astype(np.int32)], False, tuple(float(v) for v in base * 110), 1)
    return img


def ceiling_tiles(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Suspended acoustic ceiling: 2 x 2 tiles with pitted surface and a metal T-grid."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.0, 0.05), val=(0.8, 0.92))
    img = _tint(1.0 + 0.03 * _fractal(rng, size), base)
    _speckle(rng, img, int(500 * d), (1, 3), 0.35)
    _speckle(rng, img, int(260 * d), (5, 12), 0.4)  # fissures of mineral-fibre tiles
    grid = (0.55 + 0.25 * rng.random()) * 255.0
    half = size // 2
    for p in (0, half, size - 1):
        cv2.line(img, (0, p), (size - 1, p), (grid, grid, grid * 0.95), 6)
        cv2.line(img, (p, 0), (p, size - 1), (grid, grid, grid * 0.95), 6)
    return img


def fabric(rng: np.random.Generator, density: float, size: int = 256) -> Image:
    """Upholstery: a woven check with slub noise, for sofas, beds and office chairs."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.2, 0.7), val=(0.3, 0.8))
    yy, xx = np.mgrid[0:size, 0:size]
    period = int(rng.integers(12, 40))
    check = (((xx // period) + (yy // period)) % 2).astype(np.float32)
    gray = 1.0 + 0.12 * (check - 0.5) + (0.05 + 0.05 * d) * (rng.random((size, size)).astype(np.float32) - 0.5)
    return _tint(gray, base)


def cardboard(rng: np.random.Generator, density: float, size: int = 256) -> Image:
    """A shipping carton face: kraft brown, tape band, a printed label block with text and bars."""
    base = random_color(rng, hue_range=(0.06, 0.10), sat=(0.35, 0.6), val=(0.5, 0.75))
    img = _tint(1.0 + 0.06 * _fractal(rng, size, (4, 16, 64)), base)
    tape_y = size // 2
    cv2.rectangle(img, (0, tape_y - 14), (size - 1, tape_y + 14), tuple(float(v) for v in base * 200), -1)
    x0, y0 = int(rng.integers(10, size // 2)), int(rng.integers(10, size // 3))
    cv2.rectangle(img, (x0, y0), (x0 + 100, y0 + 60), (235, 235, 230), -1)
    for k in range(3):
        cv2.putText(img, _random_word(rng, 5), (x0 + 4, y0 + 16 + 18 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
    # Barcode: bars of random width, high-contrast edges.
    bx = int(rng.integers(10, size - 90))
    by = int(size * 0.7)
    x = bx
    while x < bx + 80:
        wbar = int(rng.integers(1, 4))
        if rng.random() < 0.6:
            cv2.rectangle(img, (x, by), (x + wbar - 1, by + 30), (15, 15, 15), -1)
        x += wbar
    if density > 0:
        arrow = np.array([[30, size - 40], [45, size - 70], [60, size - 40]], np.int32)
        cv2.polylines(img, [arrow], True, (30, 30, 30), 3)
    return img


def _random_word(rng: np.random.Generator, n: int) -> str:
    letters = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789"
    return "".join(letters[int(i)] for i in rng.integers(0, len(letters), size=n))


def poster(rng: np.random.Generator, width: int = 320, height: int = 320) -> Image:
    """A poster or sign: coloured background, bold shapes, a headline and lines of small text.

    Posters are drawn once per scene into a small pool and hung many times, as real buildings repeat
    signs and prints; that repetition is the aliasing that place recognition has to survive.
    """
    bg = random_color(rng, sat=(0.1, 0.9), val=(0.3, 0.95)) * 255.0
    img = np.empty((height, width, 3), np.uint8)
    img[:] = bg.astype(np.uint8)
    for _ in range(int(rng.integers(3, 8))):
        col = tuple(float(v) for v in random_color(rng, sat=(0.3, 1.0), val=(0.1, 1.0)) * 255.0)
        kind = rng.integers(0, 3)
        p = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        if kind == 0:
            q = (int(rng.integers(0, width)), int(rng.integers(0, height)))
            cv2.rectangle(img, p, q, col, -1)
        elif kind == 1:
            cv2.circle(img, p, int(rng.integers(10, width // 3)), col, -1, cv2.LINE_AA)
        else:
            pts = rng.integers(0, [width, height], size=(int(rng.integers(3, 6)), 2)).astype(np.int32)
            cv2.fillPoly(img, [pts], col, cv2.LINE_AA)
    ink = (255.0, 255.0, 255.0) if bg.mean() < 128 else (10.0, 10.0, 10.0)
    cv2.putText(img, _random_word(rng, 4), (12, 60), cv2.FONT_HERSHEY_DUPLEX, 1.6, ink, 3, cv2.LINE_AA)
    y = int(height * 0.62)
    while y < height - 12:
        words = " ".join(_random_word(rng, int(rng.integers(2, 7))) for _ in range(3))
        cv2.putText(img, words, (12, y), cv2.FONT_HERSHEY_PLAIN, 1.0, ink, 1, cv2.LINE_AA)
        y += 16
    cv2.rectangle(img, (2, 2), (width - 3, height - 3), ink, 3)
    return img


def painted_metal(rng: np.random.Generator, density: float, color: np.ndarray, size: int = 128) -> Image:
    """Powder-coated steel: nearly flat colour with scuffs; the geometry of racks gives the corners."""
    d = min(density, 4.0)
    img = _tint(1.0 + 0.04 * _fractal(rng, size, (4, 16)), color)
    _speckle(rng, img, int(30 * d), (1, 2), 0.4)
    return img


def write_png(path, img: Image) -> None:
    """Write an RGB image as PNG (OpenCV wants BGR). Raises OSError naming the path on failure."""
    if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write texture PNG {path}")


def book_spines(rng: np.random.Generator, size: int = 256) -> Image:
    """A row of book spines seen from the front: bands of random width, colour and height, with
    title bars. Stretched over a whole shelf row (one geom instead of dozens: draw calls are what
    software rendering pays for per object)."""
    img = np.full((size, size, 3), 25, np.uint8)  # the dark gap behind and above the books
    x = 0
    while x < size:
        w = int(rng.integers(6, 20))
        if rng.random() < 0.08:
            x += w  # a gap
            continue
        top = int(rng.integers(0, size // 3))
        col = tuple(float(v) for v in random_color(rng, sat=(0.3, 0.95), val=(0.15, 0.95)) * 255.0)
        cv2.rectangle(img, (x, top), (min(x + w - 2, size - 1), size - 1), col, -1)
        ink = (235.0, 225.0, 200.0) if np.mean(col) < 128 else (20.0, 20.0, 20.0)
        for yb in rng.integers(top + 8, size - 10, size=int(rng.integers(1, 3))):
            cv2.rectangle(img, (x + 2, int(yb)), (min(x + w - 4, size - 1), int(yb) + 4), ink, -1)
        x += w
    return img
