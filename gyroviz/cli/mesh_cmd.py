"""`gyroviz mesh`: write the device's bodies as GLB files."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    p = sub.add_parser("mesh", help="write the device meshes (GLB) of a geometry",
                       description="Build the watertight bodies of the device (substrate, anchors, gimbal, "
                                   "plate) and write one GLB per body, in metres, each in the frame it "
                                   "turns in. See docs/geometry.md. The meshes gyroviz shows and records ship in "
                                   "the package (gyroviz/assets); `--out gyroviz/assets` rebuilds them.")
    p.add_argument("--geometry", metavar="FILE", help="TOML geometry file (default: the built-in device)")
    p.add_argument("--out", metavar="DIR", default="assets", help="output directory (default: assets, a folder for your exports)")
    p.set_defaults(func=run)


def run(args) -> int:
    from gyroviz.geometry import build_parts, export_glb, load_toml

    geometry = load_toml(args.geometry)[0] if args.geometry else None
    paths = export_glb(args.out, geometry)
    parts = build_parts(geometry)
    print(f"gyroviz mesh: {len(paths)} bodies in {Path(args.out)}/ (metres, z up, O at the origin)")
    for body, path in paths.items():
        members = [p for p in parts.values() if p.body == body]
        desc = ", ".join(f"{p.name} ({p.material}, {len(p.mesh.faces)} faces, "
                         f"{'watertight' if p.mesh.is_watertight else 'NOT watertight'})" for p in members)
        print(f"  {path}  {path.stat().st_size:>6} bytes  {desc}")
    return 0
