"""Independent cycle-by-cycle check of an nsp recording against equations.md.

Usage: nsp run MODEL --backend cpu|gpu --record all --record-every 1 --out DIR
       python3 tests/reference/check_recording.py DIR
Needs numpy and scipy. Written from equations.md without reading the Rust
code: each recorded cycle is recomputed from the recorded previous cycle (so
errors do not compound), learning is replayed from the recorded averages and
outputs, and the final weights are compared with links/final/."""
import json, sys, numpy as np, scipy.sparse as sp
d = sys.argv[1]
m = json.load(open(f'{d}/manifest.json')); M = m['model']
areas = M['areas']; names = [a['name'] for a in areas]
cyc = np.load(f'{d}/record/cycles.npy'); T = len(cyc)
assert (cyc == np.arange(T)).all(), 'record every cycle from 0'
def sig(x, th, ep): return 1.0 / (1.0 + np.exp((th - x) / ep))
def fires(s, t):
    if t < s['start']: return False
    if s.get('end') is not None and t > s['end']: return False
    return (t - s['start']) % s['every'] == 0
stages = ['net_input', 'inhibition', 'activation', 'output', 'depression', 'average', 'refractory']
R = {(a, st): np.load(f'{d}/record/{a}.{st}.npy').reshape(T, -1).astype(np.float64) for a in names for st in stages}
classes = []
for l in M['links']:
    for c in l['classes']:
        z = np.load(f"{d}/links/initial/{l['name']}.{c['name']}.npz")
        W = sp.csr_matrix((z['data'].astype(np.float64), z['indices'], z['indptr']), shape=tuple(z['shape']))
        classes.append(dict(name=f"{l['name']}.{c['name']}", frm=l['from'], to=l['to'], sign=c['sign'], p=c['priority'],
                            th=c['threshold'], gain=c['gain'], learn=c['learn'], W=W))
# calibration
for a in areas:
    cal = a['calibration']
    for sign, key in [('excitatory', 'excitatory'), ('inhibitory', 'inhibitory')]:
        ks = [k for k in classes if k['to'] == a['name'] and k['sign'] == sign]
        F = np.mean(sum(k['p'] * np.asarray(k['W'].sum(1)).ravel() for k in ks)) if ks else 0
        for k in ks:
            g = k['gain'] if cal['mode'] == 'manual' else (cal[key] / F if F != 0 else 0.0)
            k['w'] = k['p'] * g
scale_manifest = {c['name']: c['scale'] for c in m['network']['classes']}
for k in classes:
    assert abs(k['w'] - scale_manifest[k['name']]) <= 1e-5 * max(1, abs(k['w'])), (k['name'], k['w'], scale_manifest[k['name']])
worst = 0.0
def cmp(x, y, what):
    global worst
    err = np.abs(x - y) / (1e-5 / 1e-4 + np.abs(y))  # relative with an absolute floor of 1e-5
    e = float(err.max()) if err.size else 0.0
    worst = max(worst, e)
    if e > 1e-4:
        i = int(err.argmax()); raise SystemExit(f'MISMATCH {what}: got {x.ravel()[i]} expected {y.ravel()[i]} (rel {e:.2e})')
STOP = int(sys.argv[2]) if len(sys.argv) > 2 else T
for t in range(min(T, STOP)):
    prev = {a['name']: {st: (R[(a['name'], st)][t-1] if t > 0 else None) for st in stages} for a in areas}
    for a in areas:
        n = a['size'][0] * a['size'][1]
        if t == 0:
            o0 = sig(0.0, a['neuron']['theta_output'], a['neuron']['eps_output']) if a['kind'] != 'input' else 0.0
            prev[a['name']] = {st: np.zeros(n) for st in stages}; prev[a['name']]['output'] = np.full(n, o0)
    snap = {a['name']: (R[(a['name'], 'output')][t] if a['kind'] == 'input' else prev[a['name']]['output']) for a in areas}
    for a in areas:
        nm = a['name']; p = a['neuron']
        if a['kind'] == 'input' or not fires(a['schedule'], t):
            if t > 0 and a['kind'] != 'input':
                for st in stages: cmp(R[(nm, st)][t], R[(nm, st)][t-1], f'{nm}.{st} unchanged at {t}')
            continue
        A = np.zeros(R[(nm, 'output')].shape[1]); I = np.zeros_like(A)
        for k in classes:
            if k['to'] != nm: continue
            o = snap[k['frm']]; x = np.where(o > k['th'], o - k['th'], 0.0)
            s = k['w'] * (k['W'] @ x)
            if k['sign'] == 'excitatory': A += s
            else: I += s
        g = sig(I, p['theta_inhibition'], p['eps_inhibition'])
        pv = prev[nm]
        D = p['depression_growth'] * pv['activation'] + p['depression_decay'] * pv['depression']
        r = pv['refractory'].copy()
        r = np.where((r == 0) & (D > p['depression_threshold']), p['refractory_cycles'], r)
        refr = r > 0
        phi = np.where(refr, p['refractory_gain'], 1.0)
        r = np.where(refr, r - 1, r)
        D = np.where(refr & (r == 0), 0.0, D)
        assert p['noise']['sd'] == 0, 'noise not supported by this checker'
        s = np.maximum(A * g * phi + p['decay'] * pv['activation'], 0.0)
        o = sig(s, p['theta_output'], p['eps_output'])
        avg = p['average_damping'] * s + (1 - p['average_damping']) * pv['average']
        for st, v in [('net_input', A), ('inhibition', I), ('activation', s), ('output', o), ('depression', D), ('average', avg), ('refractory', r)]:
            cmp(R[(nm, st)][t], v, f'{nm}.{st} at cycle {t}')
    for k in classes:
        L = k['learn']
        if not L or not fires(L['schedule'], t): continue
        post = R[(k['to'], 'average')][t]; pre = snap[k['frm']]
        W = k['W']; rows = np.repeat(np.arange(W.shape[0]), np.diff(W.indptr))
        c = W.data; po = post[rows]; pr = pre[W.indices]
        rule = np.array(L['rule'])
        idx = np.where(pr > L['theta_pre'], np.where(po > L['theta_post'], 0, 1), np.where(po > L['theta_post'], 2, 3))
        x = 2 * c - 1; phi2 = (1 - x * x) ** 2
        dc = L['rate'] * phi2 * np.abs(po - L['theta_post']) * np.abs(pr - L['theta_pre']) * rule[idx]
        W.data = np.clip(c + dc, 0, 1)
for k in classes:
    F = sp.load_npz(f"{d}/links/final/{k['name']}.npz")
    assert (F.indices == k['W'].indices).all()
    cmp(F.data.astype(np.float64), k['W'].data, f"final weights {k['name']}")
print(f'OK: {T} cycles, {len(classes)} classes, worst relative error {worst:.2e}')
