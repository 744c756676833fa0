"""Ranks each variant folder against a library with `heatseek query` and prints mAP and
NN per kind: every library shape of the variant's class is relevant, the variant's own
source is left out of the ranking (as protocol 2 leaves out its own source).

    python3 tools/othergen/score.py LIBRARY.hsx FOLDER [FOLDER...]

HEATSEEK names the binary (default: target/release/heatseek); QARGS adds query flags.
"""
import json, subprocess, sys, os, collections
H = os.environ.get('HEATSEEK', 'target/release/heatseek')
lib = sys.argv[1]
for folder in sys.argv[2:]:
    files = sorted(os.path.join(dp, f) for dp, _, fs in os.walk(folder) for f in fs if f.endswith(('.obj', '.ply')))
    out = subprocess.run([H, 'query', lib, *files, '--json', '-k', '100000', '--no-cache'] + os.environ.get('QARGS', '').split(),
                         capture_output=True, text=True)
    if out.returncode:
        print(out.stderr); continue
    by = collections.defaultdict(list)
    for line in out.stdout.splitlines():
        q = json.loads(line)
        qp = q['query']; cls = qp.split('/')[-2]
        stem = os.path.basename(qp).split('--')[0].split('.')[0]
        kind = os.path.basename(qp).split('--')[1].rsplit('.', 1)[0] if '--' in qp else qp.split('/')[-3]
        hits = [h for h in q['hits'] if os.path.basename(h['path']).split('.')[0] != stem]
        rel = [h['path'].split('/')[0] == cls for h in hits]
        nrel = sum(rel); s = 0; c = 0
        for i, r in enumerate(rel):
            if r: c += 1; s += c / (i + 1)
        by[kind].append((s / max(nrel, 1), rel[0]))
    for k in sorted(by):
        v = by[k]
        print(f'{folder:8s} {k:12s} n={len(v):3d} mAP {sum(a for a, _ in v)/len(v):.3f} NN {sum(n for _, n in v)/len(v):.3f}')
