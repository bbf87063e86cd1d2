#!/usr/bin/env python3
"""The x/y oscillation, predicted and measured, for both derivative readings of the rate PID.

Prediction (the linearised analysis in docs/reproduction.md): small angles, psi = 0, motor lag
T_m, Table 3 gains. The pitch loop theta/theta_c = N(s)/D(s) with
  derivative on the measurement: N = kwp kp,                D = T_m s^3 + (1 + kwd) s^2 + kwp s + kwp kp
  derivative on the error:       N = kwd kp s + kwp kp,     D = T_m s^3 + (1 + kwd) s^2 + (kwp + kwd kp) s + kwp kp
and the x loop inside the boundary layer (the SMC, whose law is linear there with slope
k = (D + eta)/eps, half that for the paper's sigmoid): s^2 D + N ((lambda + k) s + lambda k) = 0.
Outside the layer the law is a relay of +-(D + eta); its describing function 4M/(pi A) on the
loop from U to s, L = N (s + lambda) / (s^2 D), gives the relay cycle where arg L = -180 deg.

Measurement: `executive sim --out` per case; the x error's amplitude (half its peak to peak) and
frequency (zero crossings about the window's mean) over 5 s windows from t = 10 s.

    executive/benches/oscillation.py [path/to/executive]     (default target/debug/executive)
Standard library only.
"""

import cmath
import csv
import math
import os
import subprocess
import sys
import tempfile

KP, KWP, KWD, TM = 4.5, 6.0, 0.2, 0.1
LAMBDA, K = 1.1 ** (13 / 15), (1.0 + 0.01) / 0.2
RELAY = 1.0 + 0.01


def loops(derivative):
    if derivative == "measurement":
        return [KWP * KP], [TM, 1 + KWD, KWP, KWP * KP]
    return [KWD * KP, KWP * KP], [TM, 1 + KWD, KWP + KWD * KP, KWP * KP]


def poly_eval(p, x):
    return sum(c * x ** (len(p) - 1 - i) for i, c in enumerate(p))


def poly_mul(a, b):
    out = [0.0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def poly_add(a, b):
    n = max(len(a), len(b))
    a, b = [0.0] * (n - len(a)) + a, [0.0] * (n - len(b)) + b
    return [x + y for x, y in zip(a, b)]


def roots(p):
    """Durand-Kerner: all roots of the polynomial p (highest power first)."""
    p = [c / p[0] for c in p]
    z = [(0.4 + 0.9j) ** k for k in range(len(p) - 1)]
    for _ in range(500):
        z = [zi - poly_eval(p, zi) / math.prod(zi - zj for j, zj in enumerate(z) if j != i) for i, zi in enumerate(z)]
    return sorted(z, key=lambda r: -r.real)


def dominant(derivative, slope):
    n, d = loops(derivative)
    char = poly_add(poly_mul([1.0, 0.0, 0.0], d), poly_mul(n, [LAMBDA + slope, LAMBDA * slope]))
    return roots(char)[0]


def relay_cycle(derivative):
    n, d = loops(derivative)
    loop = lambda w: poly_eval(n, 1j * w) * (1j * w + LAMBDA) / ((1j * w) ** 2 * poly_eval(d, 1j * w))
    # arg L in (-360, 0]: -180 + (the integrators' -180 + the lead of s + lambda) at low
    # frequency, falling through -180 once the attitude loop's lag wins.
    phase = lambda w: (math.degrees(cmath.phase(loop(w))) + 360) % 360 - 360
    w = 0.5
    while not (phase(w) > -180 >= phase(w + 0.001)):
        w += 0.001
    a = 4 * RELAY * abs(loop(w)) / math.pi
    return w, a / abs(1j * w + LAMBDA)


def measure(exe, scenario, controller, boundary, derivative, workdir):
    name = f"{scenario}-{controller}-{boundary}-{derivative}"
    config = os.path.join(workdir, name + ".toml")
    with open(config, "w") as f:
        f.write(f'[attitude]\nderivative = "{derivative}"\n[position]\nboundary = "{boundary}"\ncontroller = "{controller}"\n')
    out = os.path.join(workdir, name)
    subprocess.run([exe, "sim", "--scenario", scenario, "--config", config, "--out", out], check=True, capture_output=True)
    with open(os.path.join(out, "trace.csv")) as f:
        rows = [(float(r["t"]), float(r["x"]) - float(r["x_ref"]), abs(float(r["s_x"]))) for r in csv.DictReader(f)]
    windows = []
    for lo in (10, 15, 20, 25):
        e = [x for t, x, _ in rows if lo <= t < lo + 5]
        mean = sum(e) / len(e)
        crossings = [i for i, (a, b) in enumerate(zip(e, e[1:])) if (a - mean) * (b - mean) < 0]
        hz = (len(crossings) - 1) / 2 / ((crossings[-1] - crossings[0]) * 0.005) if len(crossings) > 2 else 0.0
        windows.append(((max(e) - min(e)) / 2, hz))
    late = [s for t, _, s in rows if t >= 10]
    outside = sum(1 for s in late if s > 0.2) / len(late)
    return windows, outside


def main():
    exe = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..", "target", "debug", "executive")
    print("Predicted (x loop, SMC, inside the boundary layer): dominant root, rad/s")
    for derivative in ("measurement", "error"):
        for boundary, slope in (("saturation", K), ("sigmoid", K / 2)):
            r = dominant(derivative, slope)
            verdict = "grows" if r.real > 0 else "decays"
            print(f"  {derivative:<11} {boundary:<10} {r.real:+.2f} ± {abs(r.imag):.2f}j  ({abs(r.imag) / 2 / math.pi:.2f} Hz, {verdict} at {abs(r.real):.2f}/s)")
    print("Predicted relay cycle (outside the layer): frequency, x amplitude")
    for derivative in ("measurement", "error"):
        w, amplitude = relay_cycle(derivative)
        print(f"  {derivative:<11} {w / 2 / math.pi:.2f} Hz, {amplitude:.3f} m")
    print("Measured x error: amplitude (m) @ frequency (Hz) over t = 10-15, 15-20, 20-25, 25-30 s; share of t >= 10 s with |s_x| > eps")
    with tempfile.TemporaryDirectory() as workdir:
        for scenario in ("setpoint", "helix"):
            for controller in ("smc", "ntsmc"):
                for boundary in ("saturation", "sigmoid"):
                    for derivative in ("measurement", "error"):
                        windows, outside = measure(exe, scenario, controller, boundary, derivative, workdir)
                        cells = "  ".join(f"{a:.4f}@{hz:.2f}" for a, hz in windows)
                        print(f"  {scenario:<8} {controller:<5} {boundary:<10} {derivative:<11} {cells}  outside {outside:.2f}")


if __name__ == "__main__":
    main()
