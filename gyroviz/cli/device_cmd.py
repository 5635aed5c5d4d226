"""`gyroviz device`: masses, inertias, stiffnesses, frequencies and j1..j4 of a geometry."""

from __future__ import annotations

from pathlib import Path

from gyroviz.cli.common import print_json
from gyroviz.errors import ParameterError


def register(sub) -> None:
    p = sub.add_parser("device", help="mass properties, stiffness and nondimensional parameters of a geometry",
                       description="Derive the inertias (from the meshes), the torsional and electrostatic "
                                   "stiffnesses, damping, drive and the nondimensional parameters (eq. 8) of "
                                   "a device geometry. See docs/geometry.md.")
    p.add_argument("--geometry", metavar="FILE", help="TOML geometry file (default: the built-in device)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--params-out", metavar="FILE",
                   help="also write the Params as a TOML file for `gyroviz simulate --config FILE`")
    p.set_defaults(func=execute)


def _params_toml(params) -> str:
    lines = ["# nondimensional parameters (eq. 8) written by `gyroviz device`", "[params]"]
    return "\n".join(lines + [f"{k} = {v!r}" for k, v in params.to_dict().items()]) + "\n"


def execute(args) -> int:
    from gyroviz.geometry import design, load_toml

    geometry, operation = load_toml(args.geometry) if args.geometry else (None, None)
    d = design(geometry, operation)
    if args.params_out:
        out = Path(args.params_out)
        if out.exists():
            raise ParameterError(f"--params-out {str(out)!r} exists; allowed: a path that does not exist yet")
        tmp = out.with_name(out.name + ".part")
        tmp.write_text(_params_toml(d.params))
        tmp.replace(out)
    r = d.to_dict()
    if args.json:
        print_json(r)
        return 0
    m, I, k, f, n = r["masses_kg"], r["inertia_kg_m2"], r["stiffness"], r["frequencies_hz"], r["nondimensional"]
    op, dev = r["operation"], d.device
    print(f"gyroviz device: {args.geometry or 'built-in geometry'} (docs/geometry.md)")
    print(f"  masses      gimbal {m['gimbal']:.4g} kg   plate {m['plate']:.4g} kg "
          f"(gold proof mass {m['proof_mass']:.4g} kg)")
    print(f"  gimbal      Ix {I['Ix']:.4e}  Iy {I['Iy']:.4e}  Iz {I['Iz']:.4e} kg m^2 (frame + inner bars, about O)")
    print(f"  plate       Jx {I['Jx']:.4e}  Jy {I['Jy']:.4e}  Jz {I['Jz']:.4e} kg m^2 (plate + proof mass, about O)")
    print(f"  bars        k11 {k['k11_bars']:.4e}  k21 {k['k21_bars']:.4e} N m/rad "
          f"(G = {k['G_width_Pa'] / 1e9:.1f} / {k['G_thickness_Pa'] / 1e9:.1f} GPa, <110> bars)")
    print(f"  bias        drive {op['drive_bias']:.4g} V (ac {op['drive_ac']:.4g} V), sense {op['sense_bias']:.4g} V"
          f"{' (solved for w = 1)' if d.operation.sense_bias is None else ''}")
    print(f"  net         k11 {k['k11']:.4e}  k12 {k['k12']:.4e}  k21 {k['k21']:.4e}  k22 {k['k22']:.4e}")
    print(f"  damping     Q1 {op['Q1']:.4g}  Q2 {op['Q2']:.4g}  C1 {dev.C1:.4e}  C2 {dev.C2:.4e} N m s/rad")
    print(f"  drive       M0 {dev.M0:.4e} N m at P = (1 + {op['sigma']:g}) omega1,  Omega_z {op['Omega_z_dps']:g} deg/s")
    print(f"  frequencies f1 {f['f1']:.2f} Hz  f2 {f['f2']:.2f} Hz  (bars alone: {f['f1_bars']:.2f}, {f['f2_bars']:.2f} Hz)")
    print(f"  touchdown   phi {r['touchdown_rad']['phi']:.4g} rad, theta {r['touchdown_rad']['theta']:.4g} rad")
    print("  nondimensional (eq. 8):")
    print("    " + "  ".join(f"{key} {n[key]:.6g}" for key in ("j1", "j2", "j3", "j4", "w")))
    print("    " + "  ".join(f"{key} {n[key]:.6g}" for key in ("alpha1", "alpha2", "c1", "c2", "f0", "omega_z")))
    if args.params_out:
        print(f"  params written to {args.params_out} (use: gyroviz simulate --config {args.params_out})")
    return 0
