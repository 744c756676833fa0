"""A second variant generator, unlike `heatseek variants`: a check on transformations our
own generator does not make (README, "A second generator"). Needs numpy.

    python3 tools/othergen/make.py COLLECTION OUT [KIND,KIND...]

COLLECTION holds one folder per class of OBJ meshes (as ../shared/data/poses); OUT/KIND/
CLASS/NAME.obj gets one variant per mesh and kind. Deterministic (seeded by class, file
and kind). Kinds:

  split50, split30   faces cut by a plane in a random direction, 50% / 30% of the area on
                     one side (by face centroid, a jagged cut, uncapped), that side moved
                     20% of the bounding-box diagonal along the plane's normal
  splitpca           the same through the area median along the principal axis
  plane15, plane30   15% / 30% of the area cut away by a plane in a random direction,
                     the largest piece kept
  shot5              5% of the vertices moved 4 mean edges in random directions
  shotd              2% of the vertices moved N(0, (5% of the diagonal)^2) per coordinate
  lscale2, lscale3   a ball of radius 15% / 20% of the diagonal about a random vertex
                     scaled x2 / x3, with a smooth fall-off
  lscalehard         a ball of radius 12% scaled x1.8 with no fall-off (torn edges)
  cluster60, cluster30  vertex clustering on a 60^3 / 30^3 grid (decimation by welding)
  noised05, noised1  Gaussian noise of 0.5% / 1% of the diagonal per coordinate
  shatter2, shatter3 faces cut by 2 / 3 random planes (each through an area quantile in
                     0.35..0.65), every connected piece left open and moved 15% of the
                     diagonal away from the centre (on the 31 poses: 3..10 / 5..16
                     pieces over 1% of the area, the largest 47% / 38% at the median)
  addbox             a closed box of 12 triangles, side 20% of the diagonal, its centre on
                     a random vertex of the shape (overlapping it, a separate part)
  addball            a UV sphere (16 x 32), radius 12% of the diagonal, centred a random
                     vertex's position pushed out by half a radius along the bounding box's
                     longest axis (intersecting the surface, a separate part)
  qdec97, qdec99     quadric edge-collapse decimation to 3% / 1% of the faces (needs the
                     fast-simplification package: pip install fast-simplification; not
                     made unless named)
"""
import sys, os, zlib, numpy as np

def read_obj(p):
    V, F = [], []
    for line in open(p):
        if line.startswith('v '):
            V.append([float(x) for x in line.split()[1:4]])
        elif line.startswith('f '):
            idx = [int(t.split('/')[0]) for t in line.split()[1:]]
            for i in range(1, len(idx) - 1):
                F.append([idx[0] - 1, idx[i] - 1, idx[i + 1] - 1])
    return np.array(V), np.array(F)

def write_obj(p, V, F):
    with open(p, 'w') as f:
        for v in V: f.write('v %.9g %.9g %.9g\n' % tuple(v))
        for t in F: f.write('f %d %d %d\n' % tuple(t + 1))

def compact(V, F):
    used = np.unique(F)
    m = -np.ones(len(V), int); m[used] = np.arange(len(used))
    return V[used], m[F]

def areas(V, F):
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)

def components(V, F):
    n = len(V); parent = np.arange(n)
    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]; x = parent[x]
        return x
    for a, b, c in F:
        for u, w in ((a, b), (b, c)):
            ru, rw = find(u), find(w)
            if ru != rw: parent[ru] = rw
    roots = np.array([find(f[0]) for f in F])
    return roots

def largest(V, F):
    r = components(V, F); A = areas(V, F)
    keys = np.unique(r); best = max(keys, key=lambda k: A[r == k].sum())
    return compact(V, F[r == best])

def rand_dir(rng):
    d = rng.normal(size=3); return d / np.linalg.norm(d)

def side_offset(V, F, d, frac):
    """Offset o such that faces with centroid·d > o hold `frac` of the area."""
    c = V[F].mean(axis=1) @ d; A = areas(V, F)
    order = np.argsort(-c); cum = np.cumsum(A[order]) / A.sum()
    return c[order][np.searchsorted(cum, frac)]

def pca_dir(V):
    X = V - V.mean(0); w, U = np.linalg.eigh(X.T @ X); return U[:, -1]

def split(V, F, rng, frac, pca=False):
    d = pca_dir(V) if pca else rand_dir(rng); o = side_offset(V, F, d, frac)
    c = V[F].mean(axis=1) @ d
    diag = np.linalg.norm(V.max(0) - V.min(0))
    a, b = F[c > o], F[c <= o]
    Va, Fa = compact(V, a); Vb, Fb = compact(V, b)
    Va = Va + d * 0.2 * diag
    return np.vstack([Va, Vb]), np.vstack([Fa, Fb + len(Va)])

def shatter(V, F, rng, planes):
    """Faces cut by `planes` random planes, each through a random area quantile in
    0.35..0.65 along its normal (so up to 2^planes pieces, limbs cut off on their own);
    every connected piece open and jagged, moved 15% of the diagonal away from the centre."""
    C = V[F].mean(axis=1); diag = np.linalg.norm(V.max(0) - V.min(0))
    code = np.zeros(len(F), np.int64)
    for _ in range(planes):
        d = rand_dir(rng); o = np.quantile(C @ d, rng.uniform(0.35, 0.65))
        code = code * 2 + (C @ d > o)
    Vs, Fs, base = [], [], 0
    for c in np.unique(code):
        Vp, Fp = compact(V, F[code == c])
        away = Vp.mean(0) - V.mean(0); away /= max(np.linalg.norm(away), 1e-12)
        Vs.append(Vp + 0.15 * diag * away); Fs.append(Fp + base); base += len(Vp)
    return np.vstack(Vs), np.vstack(Fs)

def quadric(V, F, rng, reduction):
    """Quadric edge-collapse decimation (the `fast-simplification` package, pip; only
    these kinds need it), `reduction` of the faces removed."""
    import fast_simplification
    Vd, Fd = fast_simplification.simplify(V.astype(np.float32), F.astype(np.int32),
                                          target_reduction=reduction)
    return Vd.astype(float), Fd.astype(np.int64)

def partial(V, F, rng, frac):
    d = rand_dir(rng); o = side_offset(V, F, d, frac)
    c = V[F].mean(axis=1) @ d
    return largest(V, F[c <= o])

def shot(V, F, rng, frac, mag):
    e = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    V = V.copy(); idx = rng.choice(len(V), int(frac * len(V)), replace=False)
    for i in idx: V[i] += rand_dir(rng) * mag * e
    return V, F

def local_scale(V, F, rng, frac_r, s):
    diag = np.linalg.norm(V.max(0) - V.min(0)); c = V[rng.integers(len(V))]
    d = np.linalg.norm(V - c, axis=1); r = frac_r * diag
    w = np.clip(1 - d / r, 0, 1) ** 2  # smooth falloff
    return c + (V - c) * (1 + (s - 1) * w)[:, None], F

def local_scale_hard(V, F, rng, frac_r, s):
    diag = np.linalg.norm(V.max(0) - V.min(0)); c = V[rng.integers(len(V))]
    d = np.linalg.norm(V - c, axis=1); inside = d < frac_r * diag
    V = V.copy(); V[inside] = c + (V[inside] - c) * s
    return V, F

def cluster(V, F, rng, cells):
    diag = np.linalg.norm(V.max(0) - V.min(0)); h = diag / cells
    key = np.floor((V - V.min(0)) / h).astype(np.int64)
    _, rep, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    Vn = np.zeros((len(rep), 3)); cnt = np.zeros(len(rep))
    np.add.at(Vn, inv, V); np.add.at(cnt, inv, 1); Vn /= cnt[:, None]
    Fn = inv[F]
    ok = (Fn[:, 0] != Fn[:, 1]) & (Fn[:, 1] != Fn[:, 2]) & (Fn[:, 0] != Fn[:, 2])
    Fn = np.unique(np.sort(Fn[ok], axis=1), axis=0, return_index=True)[1]
    Fn = inv[F][ok][np.sort(Fn)]
    return compact(Vn, Fn)

def noise_diag(V, F, rng, s):
    diag = np.linalg.norm(V.max(0) - V.min(0))
    return V + rng.normal(size=V.shape) * s * diag, F

def shot_diag(V, F, rng, frac, s):
    diag = np.linalg.norm(V.max(0) - V.min(0))
    V = V.copy(); idx = rng.choice(len(V), int(frac * len(V)), replace=False)
    V[idx] += rng.normal(size=(len(idx), 3)) * s * diag
    return V, F

BOX_V = np.array([[x, y, z] for x in (-.5, .5) for y in (-.5, .5) for z in (-.5, .5)])
BOX_F = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])

def uv_sphere(rings, segs):
    V = [[0, 0, 1]] + [[np.sin(np.pi * i / rings) * np.cos(2 * np.pi * j / segs),
                        np.sin(np.pi * i / rings) * np.sin(2 * np.pi * j / segs),
                        np.cos(np.pi * i / rings)] for i in range(1, rings) for j in range(segs)] + [[0, 0, -1]]
    F, at = [], lambda i, j: 1 + (i - 1) * segs + j % segs
    for j in range(segs):
        F.append([0, at(1, j), at(1, j + 1)])
        F.append([len(V) - 1, at(rings - 1, j + 1), at(rings - 1, j)])
    for i in range(1, rings - 1):
        for j in range(segs):
            F += [[at(i, j), at(i + 1, j), at(i + 1, j + 1)], [at(i, j), at(i + 1, j + 1), at(i, j + 1)]]
    return np.array(V, float), np.array(F)

def add_mesh(V, F, Vp, Fp):
    return np.vstack([V, Vp]), np.vstack([F, Fp + len(V)])

def add_box(V, F, rng, side):
    diag = np.linalg.norm(V.max(0) - V.min(0))
    return add_mesh(V, F, V[rng.integers(len(V))] + BOX_V * side * diag, BOX_F)

def add_ball(V, F, rng, radius):
    diag = np.linalg.norm(V.max(0) - V.min(0)); r = radius * diag
    axis = np.zeros(3); axis[np.argmax(V.max(0) - V.min(0))] = 1.0
    Vs, Fs = uv_sphere(16, 32)
    return add_mesh(V, F, V[rng.integers(len(V))] + 0.5 * r * axis + Vs * r, Fs)

KINDS = {
    'lscale2': lambda V, F, r: local_scale(V, F, r, 0.15, 2.0),
    'lscale3': lambda V, F, r: local_scale(V, F, r, 0.2, 3.0),
    'lscalehard': lambda V, F, r: local_scale_hard(V, F, r, 0.12, 1.8),
    'cluster60': lambda V, F, r: cluster(V, F, r, 60),
    'cluster30': lambda V, F, r: cluster(V, F, r, 30),
    'noised05': lambda V, F, r: noise_diag(V, F, r, 0.005),
    'noised1': lambda V, F, r: noise_diag(V, F, r, 0.01),
    'shotd': lambda V, F, r: shot_diag(V, F, r, 0.02, 0.05),
    'splitpca': lambda V, F, r: split(V, F, r, 0.5, True),
    'split50': lambda V, F, r: split(V, F, r, 0.5),
    'split30': lambda V, F, r: split(V, F, r, 0.3),
    'plane15': lambda V, F, r: partial(V, F, r, 0.15),
    'plane30': lambda V, F, r: partial(V, F, r, 0.3),
    'shot5': lambda V, F, r: shot(V, F, r, 0.05, 4.0),
    'shatter2': lambda V, F, r: shatter(V, F, r, 2),
    'shatter3': lambda V, F, r: shatter(V, F, r, 3),
    'addbox': lambda V, F, r: add_box(V, F, r, 0.2),
    'addball': lambda V, F, r: add_ball(V, F, r, 0.12),
    'qdec97': lambda V, F, r: quadric(V, F, r, 0.97),
    'qdec99': lambda V, F, r: quadric(V, F, r, 0.99),
}
# Kinds made when none are named: all but those that need a package beyond numpy.
DEFAULT = [k for k in KINDS if not k.startswith('qdec')]

src, out = sys.argv[1], sys.argv[2]
only = sys.argv[3].split(',') if len(sys.argv) > 3 else DEFAULT
unknown = [k for k in only if k not in KINDS]
if unknown:
    sys.exit(f'unknown kind(s) {unknown}; kinds: {list(KINDS)}')
for cls in sorted(os.listdir(src)):
    for fn in sorted(os.listdir(os.path.join(src, cls))):
        if not fn.endswith('.obj'): continue
        V, F = read_obj(os.path.join(src, cls, fn))
        for k, f in KINDS.items():
            if k not in only: continue
            rng = np.random.default_rng(zlib.crc32(f'{cls}/{fn}/{k}'.encode()))
            Vv, Fv = f(V, F, rng)
            d = os.path.join(out, k, cls); os.makedirs(d, exist_ok=True)
            write_obj(os.path.join(d, fn), Vv, Fv)
