"""Procedural surface textures: pure functions from a seeded generator to HxWx3 uint8 RGB images.

Nothing here is downloaded: paint, wallpaper, brick, wood planks, carpet, tiles, concrete, ceiling
tiles, metal, fabric, cardboard, windows, posters, prints and signs are drawn with numpy and OpenCV
from the `rng` passed in, so one seed gives the same images bit for bit. `density` is the scene's texture_density knob in [0, 4] (1 = default): it
scales how much fine detail (speckle, grain, stains) a surface carries; 0 leaves nearly flat colours.

Why detail matters: ORB finds corners (FAST) where intensity changes sharply in two directions; plain
paint and flat colours give none, so the finishes set how trackable a scene is. They imitate real
ones (issue 10): painted walls nearly blank, detail where buildings have it (brick, tiles, books,
signs, furniture edges), not a speckle on every surface.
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
    base = random_color(rng, sat=(0.0, 0.12), val=(0.6, 0.85))  # galvanised grey, white or pale blue
    img = _tint(1.0 + 0.03 * _fractal(rng, size, (4, 16, 64)), base)
    seam = tuple(float(v) for v in base * 255.0 * 0.45)
    bolt = tuple(float(v) for v in base * 255.0 * 0.3)
    pw = size // 4
    for k in range(4):
        x = k * pw
        cv2.line(img, (x, 0), (x, size - 1), seam, 4)
        for y in range(pw // 4, size, pw // 2):
            cv2.circle(img, (x + 12, y), 4, bolt, -1)
            cv2.circle(img, (x + pw - 12, y), 4, bolt, -1)
    _speckle(rng, img, int(20 * d), (3, 8), 0.1)  # dents and dirt, faint: cladding is plain from afar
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
    _speckle(rng, img, int(20 * d), (1, 2), 0.15)
    _speckle(rng, img, int(15 * d), (3, 6), 0.2)  # knots
    return img


def carpet(rng: np.random.Generator, density: float, size: int = 512, motif: bool = False,
           sat=(0.2, 0.6), val=(0.35, 0.7)) -> Image:
    """Loop-pile carpet: fine fleck noise over carpet-tile steps; motif=True adds a woven diamond
    pattern (a rug). Muted: real carpet reads as a soft grain, not as confetti."""
    d = min(density, 4.0)
    base = random_color(rng, sat=sat, val=val)
    fine = rng.random((size // 2, size // 2)).astype(np.float32)
    fine = cv2.resize(fine, (size, size), interpolation=cv2.INTER_NEAREST)
    gray = 1.0 + (0.04 + 0.05 * d) * (fine - 0.5) + 0.05 * _fractal(rng, size, (8, 32))
    img = _tint(gray, base)
    accent = random_color(rng, sat=(0.3, 0.8), val=(0.3, 0.9)) * 255.0
    # Flecks in a muted accent: enough for corners, not so strong that the floor takes all of
    # ORB's 2000 features from the walls (ORB keeps the strongest corners, wherever they are).
    accent = 0.25 * accent + 0.75 * base * 255.0
    for _ in range(int(40 * d)):
        c = (int(rng.integers(0, size)), int(rng.integers(0, size)))
        cv2.circle(img, c, int(rng.integers(3, 8)), tuple(float(v) for v in accent), -1)
    _speckle(rng, img, int(30 * d), (3, 7), 0.06)
    # Carpet tiles, 4 x 4 per image, laid with alternating pile direction: a tone step at each edge.
    ts = size // 4
    for i in range(4):
        for j in range(4):
            if (i + j) % 2:
                blk = img[i * ts : (i + 1) * ts, j * ts : (j + 1) * ts].astype(np.float32)
                img[i * ts : (i + 1) * ts, j * ts : (j + 1) * ts] = np.clip(blk * 0.93, 0, 255).astype(np.uint8)
    _speckle(rng, img, int(10 * d), (8, 16), 0.06)  # stains
    # A woven motif every `step` px: coarse enough to survive mipmapping at 2-4 m.
    if d > 0 and motif:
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
    img = _tint(tone_img * (1.0 + (0.02 + 0.03 * d) * marble), base)
    for k in range(n + 1):
        p = min(k * ts, size - 1)
        cv2.line(img, (0, p), (size - 1, p), tuple(float(v) for v in grout), 4)
        cv2.line(img, (p, 0), (p, size - 1), tuple(float(v) for v in grout), 4)
    _speckle(rng, img, int(10 * d), (2, 6), 0.08)
    return img


def concrete(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Industrial concrete floor: mottled grey, aggregate specks, a few hairline cracks."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.0, 0.08), val=(0.5, 0.7))
    img = _tint(1.0 + (0.04 + 0.02 * d) * _fractal(rng, size, (3, 8, 32)), base)
    _speckle(rng, img, int(150 * d), (1, 2), 0.06)  # aggregate, faint: a power-floated slab
    _speckle(rng, img, int(8 * d), (12, 26), 0.08)  # patches and oil stains
    for _ in range(int(3 * d)):
        pts = np.cumsum(rng.normal(0, 12, size=(12, 2)), axis=0) + rng.integers(0, size, size=2)
        cv2.polylines(img, [pts.astype(np.int32)], False, tuple(float(v) for v in base * 110), 1)
    return img


def ceiling_tiles(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Suspended acoustic ceiling: 2 x 2 tiles with pitted surface and a metal T-grid."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.0, 0.05), val=(0.8, 0.92))
    img = _tint(1.0 + 0.03 * _fractal(rng, size), base)
    _speckle(rng, img, int(600 * d), (1, 2), 0.07)  # the fine pits of mineral-fibre tiles: a faint grain
    _speckle(rng, img, int(40 * d), (3, 6), 0.06)
    grid = (0.78 + 0.14 * rng.random()) * 255.0  # the white-painted T-grid
    half = size // 2
    for p in (0, half, size - 1):
        cv2.line(img, (0, p), (size - 1, p), (grid, grid, grid * 0.95), 6)
        cv2.line(img, (p, 0), (p, size - 1), (grid, grid, grid * 0.95), 6)
    return img


def fabric(rng: np.random.Generator, density: float, size: int = 256) -> Image:
    """Upholstery: a woven check with slub noise, for sofas, beds and office chairs."""
    d = min(density, 4.0)
    base = random_color(rng, sat=(0.1, 0.5), val=(0.3, 0.8))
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
    # Fastest zlib level: the light-mapped scenes write several megapixels per episode (level 3, the
    # default, took 2 s of an apartment's generation for files a third smaller)
    if not cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1]):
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


# -- finishes of real buildings (issue 10): mostly plain, detail where buildings have it ----------------

def paint(rng: np.random.Generator, density: float, size: int = 256) -> Image:
    """Emulsion paint on plaster, grey-white (the material's rgba gives the colour): broad roller
    shading of +-3 %, a faint fine stipple and a few light scuffs. Nearly textureless on purpose:
    at 1-3 m it gives ORB almost nothing, as painted walls do. density scales stipple and scuffs."""
    d = min(density, 4.0)
    gray = 1.0 + 0.03 * _fractal(rng, size, (2, 6)) + (0.004 + 0.006 * d) * (rng.random((size, size)).astype(np.float32) - 0.5)
    img = _tint(gray, np.array([0.96, 0.96, 0.96], np.float32))
    _scratches(rng, img, int(4 * d), (8, 30), 0.04)  # a few scuffs, barely darker than the paint
    _speckle(rng, img, int(3 * d), (2, 5), 0.05)
    return img


def wallpaper(rng: np.random.Generator, density: float, size: int = 256) -> Image:
    """Wallpaper: a two-tone repeat (stripes, a diamond trellis or a dot lattice) in muted colours,
    the print slightly soft. Structured and repetitive: corners, but corners that alias."""
    base = random_color(rng, sat=(0.05, 0.3), val=(0.7, 0.92))
    ink = np.clip(base * rng.uniform(0.72, 0.88), 0, 1) * 255.0
    img = _tint(1.0 + 0.02 * _fractal(rng, size, (4, 16)), base)
    col = tuple(float(v) for v in ink)
    kind = int(rng.integers(3))
    step = size // int(rng.choice([4, 8]))
    if kind == 0:  # stripes, one broad and one thin per repeat
        for x in range(0, size, step):
            cv2.rectangle(img, (x, 0), (x + step // 3, size - 1), col, -1)
            cv2.line(img, (x + step // 2 + 3, 0), (x + step // 2 + 3, size - 1), col, 2)
    elif kind == 1:  # diamond trellis
        for k in range(-size, 2 * size, step):
            cv2.line(img, (k, 0), (k + size, size), col, 3, cv2.LINE_AA)
            cv2.line(img, (k, size), (k + size, 0), col, 3, cv2.LINE_AA)
    else:  # dot lattice, offset rows
        for j, y in enumerate(range(step // 2, size, step)):
            for x in range(step // 2 + (step // 2 if j % 2 else 0), size + step, step):
                cv2.circle(img, (x % size, y), max(3, step // 6), col, -1, cv2.LINE_AA)
    img = cv2.GaussianBlur(img, (3, 3), 0)
    if density > 0:
        _speckle(rng, img, int(4 * min(density, 4.0)), (2, 4), 0.05)
    return img


def brick(rng: np.random.Generator, density: float, size: int = 512) -> Image:
    """Exposed brick in running bond (8 courses of 4 bricks per image: tile it at ~0.55 m so a brick
    is ~0.22 x 0.07 m), per-brick tone and mottling, recessed mortar."""
    d = min(density, 4.0)
    base = random_color(rng, hue_range=(0.0, 0.06), sat=(0.45, 0.7), val=(0.45, 0.7))
    mortar = random_color(rng, sat=(0.0, 0.1), val=(0.6, 0.8)) * 255.0
    img = np.empty((size, size, 3), np.uint8)
    img[:] = mortar.astype(np.uint8)
    rows, per = 8, 4
    bh, bw = size // rows, size // per
    mott = _fractal(rng, size, (8, 32, 128))
    for r in range(rows):
        off = (bw // 2) * (r % 2)
        for c in range(-1, per + 1):
            x0, y0 = c * bw + off + 3, r * bh + 3
            x1, y1 = x0 + bw - 6, y0 + bh - 6
            tone = base * rng.uniform(0.75, 1.2)
            xa, xb = max(x0, 0), min(x1, size)
            if xb <= xa:
                continue
            g = 1.0 + (0.06 + 0.03 * d) * mott[y0:y1, xa:xb]
            img[y0:y1, xa:xb] = _tint(g, np.clip(tone, 0, 1))
    _speckle(rng, img, int(60 * d), (1, 3), 0.12)
    return img


def window_view(rng: np.random.Generator, size: int = 256) -> Image:
    """A window seen from inside by day: a bright, nearly white sky (it saturates, as windows do)
    over a soft horizon of trees or buildings, divided by a frame and a cross of mullions."""
    img = np.empty((size, size, 3), np.float32)
    t = np.linspace(0.0, 1.0, size, dtype=np.float32)[:, None]
    sky = np.array([0.86, 0.92, 1.0], np.float32)
    img[:] = (sky * (1.0 - 0.08 * t)[..., None]) * 255.0
    horizon = int(size * rng.uniform(0.6, 0.78))
    xs = np.arange(size)
    skyline = horizon - (18 * _value_noise(rng, size, 6)[0] + 8 * (rng.random(size) > 0.96)).astype(int)
    far = random_color(rng, hue_range=(0.2, 0.45), sat=(0.15, 0.4), val=(0.55, 0.75)) * 255.0
    for x in xs:
        img[skyline[x]:, x] = far
    img = np.clip(img, 0, 255).astype(np.uint8)
    frame = (235, 235, 232)
    cv2.rectangle(img, (0, 0), (size - 1, size - 1), frame, 14)
    cv2.line(img, (size // 2, 0), (size // 2, size - 1), frame, 10)
    cv2.line(img, (0, int(size * 0.4)), (size - 1, int(size * 0.4)), frame, 8)
    return img


def landscape(rng: np.random.Generator, size: int = 256) -> Image:
    """A framed print: a procedural landscape (sky gradient, sun, two mountain ridges, a lake or field)
    inside a passe-partout. Structured content, unlike noise, and distinct per design."""
    img = np.empty((size, size, 3), np.float32)
    top = random_color(rng, hue_range=(0.5, 0.65), sat=(0.2, 0.6), val=(0.6, 0.95))
    low = random_color(rng, hue_range=(0.0, 0.15), sat=(0.2, 0.6), val=(0.7, 1.0))
    t = np.linspace(0.0, 1.0, size, dtype=np.float32)[:, None, None]
    img[:] = (top * (1 - t) + low * t) * 255.0
    img = img.astype(np.uint8)
    cv2.circle(img, (int(rng.integers(40, size - 40)), int(rng.integers(40, size // 2))), int(rng.integers(12, 28)),
               tuple(float(v) for v in random_color(rng, hue_range=(0.08, 0.15), sat=(0.5, 0.9), val=(0.9, 1.0)) * 255), -1, cv2.LINE_AA)
    for k, (y0, amp) in enumerate(((0.5, 0.25), (0.65, 0.15))):
        n = int(rng.integers(4, 8))
        xs = np.linspace(0, size, n + 1)
        ys = size * (y0 - amp * rng.random(n + 1))
        pts = np.concatenate([np.stack([xs, ys], 1), [[size, size], [0, size]]]).astype(np.int32)
        col = random_color(rng, hue_range=(0.25, 0.75), sat=(0.2, 0.6), val=(0.25 + 0.2 * k, 0.5 + 0.2 * k)) * 255
        cv2.fillPoly(img, [pts], tuple(float(v) for v in col), cv2.LINE_AA)
    ground = random_color(rng, hue_range=(0.15, 0.6), sat=(0.3, 0.7), val=(0.3, 0.7)) * 255
    cv2.rectangle(img, (0, int(size * 0.8)), (size - 1, size - 1), tuple(float(v) for v in ground), -1)
    cv2.rectangle(img, (0, 0), (size - 1, size - 1), (238, 236, 230), size // 10)  # passe-partout
    return img


def text_sign(rng: np.random.Generator, text: str, size: int = 128, bg=None, ink=None) -> Image:
    """A sign plate: text centred on a flat background with a thin border (room numbers, exit signs)."""
    bg = (random_color(rng, sat=(0.0, 0.2), val=(0.85, 0.95)) * 255.0) if bg is None else np.asarray(bg, float)
    ink = (25.0, 25.0, 30.0) if ink is None else tuple(float(v) for v in ink)
    img = np.empty((size, size, 3), np.uint8)
    img[:] = np.asarray(bg).astype(np.uint8)
    scale = 2.2 if len(text) <= 3 else 1.1
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_DUPLEX, scale, 3)
    cv2.putText(img, text, ((size - tw) // 2, (size + th) // 2), cv2.FONT_HERSHEY_DUPLEX, scale, ink, 3, cv2.LINE_AA)
    cv2.rectangle(img, (3, 3), (size - 4, size - 4), ink, 3)
    return img


def foliage(rng: np.random.Generator, size: int = 256) -> Image:
    """Leaves of a house plant: overlapping ellipses in greens over a dark green shadow."""
    img = np.empty((size, size, 3), np.uint8)
    img[:] = (30, 60, 30)
    for _ in range(260):
        c = (int(rng.integers(0, size)), int(rng.integers(0, size)))
        axes = (int(rng.integers(8, 22)), int(rng.integers(4, 9)))
        col = random_color(rng, hue_range=(0.22, 0.38), sat=(0.4, 0.8), val=(0.25, 0.7)) * 255.0
        cv2.ellipse(img, c, axes, float(rng.uniform(0, 180)), 0, 360, tuple(float(v) for v in col), -1, cv2.LINE_AA)
    return img
