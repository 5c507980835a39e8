"""``python -m flakelab``: fit, eval, measure, design, match, presets and the built-in demo.

Exit status: 0 on success, 2 on bad input (one line naming file, line and reason), never a
traceback for a user error, never a partial output file (the core writes through a rename).
"""

import argparse
import json
import math
import os
import sys
import time

from . import FlakelabError, ParameterError, _native, fit_to_files, load_paint_text

def _rgb(v, fmt="{:.4f}"):
    return "(" + ", ".join(fmt.format(x) for x in v) + ")"


def summary(paint, seconds=None):
    """A short human summary of a paint file (parameters, composition, errors, time)."""
    e = paint["effective"]
    lines = [f"paint '{paint['name']}'"]
    lines.append(f"  a_eff {_rgb(e['a_eff'])}   R_eff {_rgb(e['r_eff'])}")
    lines.append(
        f"  glitter spread √δ {math.degrees(math.sqrt(e['delta'])):.2f}°   eta {e['eta']:.4f}   gloss width w {e['w']:.4f}"
    )
    pops = (paint.get("fit") or {}).get("populations") or []
    if len(pops) > 1:
        lines.append(
            "  flake populations: "
            + ", ".join(f"{p['spread_deg']:.2f}° (±{p['spread_deg_se']:.2f}°) R {_rgb(p['r_eff'], '{:.3f}')}" for p in pops)
        )
    c = paint.get("composition")
    if c:
        lines.append(
            f"  composition: substrate albedo a {_rgb(c['substrate_albedo'])}, {c.get('flake_kind', 'translucent')} flakes"
            f" of reflectance r {_rgb(c['flake_reflectance'])}"
        )
        lines.append(
            f"               {c['flake_density']:.4g} flakes/mm³ of {c['flake_area']:.0f} µm² in {c['thickness']:.1f} µm"
        )
    elif paint.get("composition_error"):
        lines.append(f"  composition: none ({paint['composition_error']})")
    f = paint.get("fit")
    if f:
        se = f["std_errors"]
        worst = max(f["per_geometry"], key=lambda g: g["log_rms"], default=None)
        where = f"; worst at {worst['incidence_deg']:g}° incidence ({worst['log_rms']:.3f})" if worst else ""
        lines.append(
            f"  fit: {f['samples']} samples, {f['loss']} loss, RMS log error {f['log_rms']:.4f} "
            f"({_native.fit_judgement(f['log_rms'])}{where}), relative RMS {f['rel_rms']:.4f}, {f['iterations']} iterations"
        )
        lines.append(
            f"  standard errors: eta ±{se['eta']:.4f}, w ±{se['w']:.5f}, √δ ±{se['glitter_spread_deg']:.3f}°"
        )
        per = ", ".join(f"{g['incidence_deg']:g}°: {g['log_rms']:.3f}" for g in f["per_geometry"])
        lines.append(f"  RMS log error per incidence: {per}")
        for u in f.get("unidentified", []):
            lines.append(f"  not identified: {u}")
        for w in f.get("warnings", []):
            lines.append(f"  warning: {w}")
    if seconds is not None:
        lines.append(f"  time {seconds * 1e3:.2f} ms")
    return "\n".join(lines)


def readings_fit_summary(paint, seconds):
    """The readings fit's report: what the readings determined, what defaults held, ΔE00, limits."""
    r = paint["readings_fit"]
    e = paint["effective"]
    lines = [f"paint '{paint['name']}' from {r['readings']} {r['kind']} readings"]
    lines.append(f"  a_eff {_rgb(e['a_eff'])}   R_eff {_rgb(e['r_eff'])}" + ("   (RGB of the fitted spectra)" if "spectra" in paint else ""))
    for d in r["parameters"]:
        se = f" ± {d['std_error']:.3g}" if d.get("std_error") is not None else ""
        lines.append(f"  {d['parameter']} = {d['value']:.5g}{se}  [{d['by']}]: {d['reason']}")
    lines.append(
        f"  ΔE00 (D65/10°) at the fitted geometries: mean {r['mean_delta_e00']:.2f}, max {r['max_delta_e00']:.2f}; "
        f"RMS relative residual {r['residual_rms']:.4f}"
    )
    for lim in r["limits"]:
        lines.append(f"  moved inside the manufacturing limits: {lim}")
    for w in r["warnings"]:
        lines.append(f"  warning: {w}")
    lines.append(f"  time {seconds * 1e3:.2f} ms")
    return "\n".join(lines)


def cmd_fit_readings(args):
    """`fit READINGS.(cxf|csv)`: a paint from multi-angle readings (README "Fit from readings")."""
    if args.output:
        _native.check_output_path(args.output)
    t0 = time.perf_counter()
    text = _native.fit_readings_file(args.measurement, name=args.name)
    seconds = time.perf_counter() - t0
    if args.output:
        _native.write_paint(text, args.output)
    if args.json:
        sys.stdout.write(text)
    else:
        print(readings_fit_summary(json.loads(text), seconds))
        if args.output:
            print(f"  wrote {args.output}")
    return 0


def cmd_fit(args):
    if not args.json and not args.output:
        raise FlakelabError("fit: give -o PAINT.json or --json")
    if _native.is_readings_file(args.measurement):
        return cmd_fit_readings(args)
    t0 = time.perf_counter()
    plot = os.path.splitext(args.output)[0] + ".polar.png" if args.output else None
    try:
        text = fit_to_files(
            args.measurement, args.output, plot, drop_invalid=args.drop_invalid,
            eta=args.eta, loss=args.loss, name=args.name, flakes=args.flakes, flake_kind=args.flake_kind,
        )
    except ParameterError as err:
        raise FlakelabError(f"fit: {err}") from None
    seconds = time.perf_counter() - t0
    paint = json.loads(text)
    if args.json:
        sys.stdout.write(text)
    else:
        print(summary(paint, seconds))
        if paint["provenance"]["dropped_invalid"]:
            print(f"  dropped {paint['provenance']['dropped_invalid']} rows below the horizon (--drop-invalid)")
        if args.output:
            print(f"  wrote {args.output} and {plot} (measured vs fitted, per incidence, log scale)")
    return 0


def cmd_eval(args):
    _native.check_output_path(args.output)
    text = _native.read_paint(args.paint)
    n = _native.eval_file(text, args.at, args.output, drop_invalid=args.drop_invalid)
    print(f"wrote {n} model values of {args.paint} at the geometry of {args.at} to {args.output}")
    return 0


def readings_table(r):
    """The readings as a table a colour technician would recognise."""
    lines = [f"multi-angle colour (illumination {r['illumination_deg']:g}°, CIELAB D65):"]
    lines.append("   aspecular      L*      a*      b*")
    for a in r["multi_angle"]:
        lab = a["lab"]
        lines.append(f"   {a['aspecular_deg']:>6g}°  {lab['l']:7.2f} {lab['a']:7.2f} {lab['b']:7.2f}")
    lines.append(f"flop index {r['flop_index']:.2f}")
    lines.append("gloss (ISO 2813): " + ", ".join(f"{g['incidence_deg']:g}° {g['gloss_units']:.1f} GU" for g in r["gloss"]))
    return "\n".join(lines)


def cmd_preview(args):
    """The exact preview of one view: a G-buffer file (written by the add-on's pass or by
    `blender --command flakelab preview`) shaded by the model with a paint, as a PNG."""
    _native.check_output_path(args.output)
    text = _load(args.paint)
    t0 = time.perf_counter()
    pv = _native.Preview(args.gbuffer)
    t1 = time.perf_counter()
    pv.write_png(text, args.output, sparkle=args.sparkle, exposure=args.exposure)
    t2 = time.perf_counter()
    print(
        f"wrote {args.output}: {pv.width}×{pv.height}, {pv.paint_pixels} paint pixels, "
        f"view loaded in {1e3 * (t1 - t0):.0f} ms, shaded and written in {1e3 * (t2 - t1):.1f} ms"
    )
    return 0


def comparison_table(c):
    """A paint against a readings file: CIELAB of both and ΔE00 per geometry."""
    lines = [f"CIELAB D65/10° ({c['colorimetry']}):", "   geometry          paint L*  a*      b*     file L*  a*      b*     ΔE00"]
    for d in c["per_geometry"]:
        p, f = d["paint"], d["file"]
        lines.append(
            f"   {d['geometry']:<16} {p['l']:7.2f} {p['a']:7.2f} {p['b']:7.2f}  {f['l']:7.2f} {f['a']:7.2f} {f['b']:7.2f}  {d['delta_e00']:6.2f}"
        )
    lines.append(f"ΔE00 mean {c['mean_delta_e00']:.2f}, max {c['max_delta_e00']:.2f}")
    for g in c["gloss"]:
        lines.append(f"{g['name']}: paint {g['paint']:.1f} GU, file {g['file']:.1f} GU")
    return "\n".join(lines)


def cmd_measure_readings(args, text):
    """`measure --at READINGS` and `measure --geometries NAME --cxf/--csv OUT`."""
    if args.at and (args.geometries or args.cxf or args.csv):
        raise FlakelabError("measure: --at compares with a readings file; --geometries with --cxf/--csv writes one (not both)")
    if args.at:
        c = json.loads(_native.measure_at(text, args.at))
        if args.json:
            print(json.dumps(c, indent=2))
        else:
            print(f"{args.paint} at the geometries of {args.at}:")
            print(comparison_table(c))
        return 0
    outs = [(k, v) for k, v in (("cxf", args.cxf), ("csv", args.csv)) if v]
    if not args.geometries or not outs:
        raise FlakelabError("measure: --geometries NAME needs --cxf OUT.cxf or --csv OUT.csv (and those need --geometries)")
    for kind, path in outs:
        if kind == "cxf" and not path.lower().endswith(".cxf"):
            raise FlakelabError(f"{path}: --cxf writes a .cxf file")
        if kind == "csv" and path.lower().endswith(".cxf"):
            raise FlakelabError(f"{path}: --csv writes a CSV, not a .cxf file")
        _native.check_output_path(path)
    name = json.loads(text)["name"]
    # CxF first: the core refuses it for an RGB paint, before any file is written.
    for _, path in outs:
        n = _native.write_paint_readings(text, args.geometries, path, name)
        print(f"wrote {n} readings of {args.paint} at {args.geometries} (and ISO 2813 gloss) to {path}")
    return 0


def cmd_measure(args):
    text = _load(args.paint)
    if args.at or args.geometries or args.cxf or args.csv:
        return cmd_measure_readings(args, text)
    readings = json.loads(_native.measure(text))
    other = None
    if args.against:
        other = _load(args.against)
        readings["delta_e00"] = [{"aspecular_deg": g, "delta_e00": d} for g, d in _native.delta_e(text, other)]
    if args.json:
        print(json.dumps(readings, indent=2))
        return 0
    print(f"{args.paint}:")
    print(readings_table(readings))
    if other is not None:
        print(f"CIEDE2000 against {args.against}: " + ", ".join(f"{d['aspecular_deg']:g}° {d['delta_e00']:.2f}" for d in readings["delta_e00"]))
    return 0


_load = load_paint_text  # a paint file, or `preset:NAME` for a built-in preset


def _num(v):
    return f"{v:.6g}"


def cmd_design(args):
    if not args.json and not args.output:
        raise FlakelabError("design: give -o NEW.json or --json")
    if args.output:
        _native.check_output_path(args.output)
    text = _load(args.paint)
    new_text, report_text = _native.design(text, args.set or [])
    report = json.loads(report_text)
    if args.output:
        _native.write_paint(new_text, args.output)
    if args.json:
        sys.stdout.write(new_text)
        return 0
    for b in report["projected"]:
        print(f"  the paint lies outside the manufacturing limits; projected: {b['parameter']} {_num(b['needed'])} → {_num(b['limit'])}")
    for m in report["moves"]:
        line = f"  {m['attribute']:<20} {_num(m['before']):>10} → {_num(m['after']):<10}"
        if m["binding"]:
            b = m["binding"]
            line += f" (asked {_num(m['requested'])}; stopped by the {b['side']} limit of {b['parameter']}, {_num(b['limit'])})"
        r = m["range"]
        line += f"   feasible now [{_num(r['lo'])}, {_num(r['hi'])}]"
        print(line)
    if not report["moves"]:
        print("  no --set given; attributes and their feasible ranges:")
        for name, r in report["ranges"].items():
            print(f"  {name:<20} {_num(report['attributes'][name]):>10}   feasible [{_num(r['lo'])}, {_num(r['hi'])}]")
    if args.output:
        print(f"  wrote {args.output}")
    return 0


def cmd_match(args):
    """`match TARGET [--from PAINT|preset:NAME] -o PAINT.json` (README "Match a target")."""
    if not args.json and not args.output:
        raise FlakelabError("match: give -o PAINT.json or --json")
    if args.output:
        _native.check_output_path(args.output)
    start = _load(args.start) if args.start else None
    note = f"preset:{args.start[7:]}" if args.start and args.start.startswith("preset:") else (f"the paint given ({args.start})" if args.start else None)
    t0 = time.perf_counter()
    text, report_text = _native.match_readings_file(args.target, start, note, args.geometries, args.name)
    seconds = time.perf_counter() - t0
    if args.output:
        _native.write_paint(text, args.output)
    if args.json:
        sys.stdout.write(text)
        return 0
    r = json.loads(report_text)
    print(f"'{json.loads(text)['name']}' matched to {args.target} ({r['kind']}; from {r['start']}); {r['objective']}")
    print("  " + "  ".join(f"{d['geometry']} {d['delta_e00']:.2f}" for d in r["per_geometry"]))
    print(f"  ΔE00 total {r['total_delta_e00']:.3f} (start {r['start_total_delta_e00']:.2f}), mean {r['mean_delta_e00']:.3f}, max {r['max_delta_e00']:.3f}")
    for g in r["gloss"] + ([r["flop_index"]] if r["flop_index"] else []):
        print(f"  {g['name']}: {g['paint']:.2f} (target {g['target']:.2f})")
    for m in r["attributes"]:
        print(f"  {m['attribute']:<20} {_num(m['before']):>10} → {_num(m['after'])}")
    for w in r["limits"]:
        print(f"  limit: {w}")
    print(f"  {r['iterations']} iterations, {seconds * 1e3:.1f} ms")
    if args.output:
        print(f"  wrote {args.output}")
    return 0


def cmd_presets(args):
    names = _native.preset_names()
    if args.name:
        if args.name not in names:
            _native.preset(args.name)  # raises with the list of names
        text = _native.preset(args.name)
        if args.output:
            _native.write_paint(text, args.output)
            print(f"wrote preset {args.name} to {args.output}")
        else:
            sys.stdout.write(text)
        return 0
    if args.json:
        print(json.dumps({n: json.loads(_native.preset(n)) for n in names}, indent=2))
        return 0
    print(f"{'preset':<20} {'shade HSL':<22} {'glitter HSL':<22} {'spread':>7} {'gloss':>6}  source")
    for n in names:
        p = json.loads(_native.preset(n))
        a = p["attributes"]
        src = p["provenance"]["input"].split(":", 1)[1].split(", sampled")[0].strip()
        print(
            f"{n:<20} {a['shade_hue']:5.0f}° {a['shade_saturation']:.2f} {a['shade_lightness']:.3f}   "
            f"{a['glitter_hue']:5.0f}° {a['glitter_saturation']:.2f} {a['glitter_intensity']:.3f}   "
            f"{a['glitter_spread']:5.2f}° {a['gloss_spread']:5.2f}°  {src}"
        )
    return 0


def cmd_demo(args):
    """The main job on built-in data: make the sample measurement, fit it, evaluate the fit."""
    out = args.out
    os.makedirs(out, exist_ok=True)
    steps = []
    t0 = time.perf_counter()
    ref = _native.sample_paint()
    reference = json.loads(ref)
    meas = os.path.join(out, "sample_measurement.csv")
    n = _native.write_paper_grid(ref, meas, noise=0.01, seed=2004)
    steps.append(("sample measurement", meas, time.perf_counter() - t0))
    t1 = time.perf_counter()
    text = _native.fit_file(meas, name=reference["name"])
    fit_s = time.perf_counter() - t1
    paint_path = os.path.join(out, "sample_paint.json")
    _native.write_paint(text, paint_path)
    steps.append(("fit", paint_path, time.perf_counter() - t1))
    t3 = time.perf_counter()
    plot = os.path.join(out, "sample_paint.polar.png")
    _native.write_polar_plot(text, meas, plot)
    steps.append(("polar plots", plot, time.perf_counter() - t3))
    t2 = time.perf_counter()
    model = os.path.join(out, "sample_model.csv")
    _native.eval_file(text, meas, model)
    steps.append(("model at the measurement", model, time.perf_counter() - t2))
    paint = json.loads(text)
    print(f"Sample measurement: {n} samples of the built-in reference paint, 1 % noise")
    print("reference " + summary(reference))
    print(summary(paint, fit_s))
    e, r = paint["effective"], reference["effective"]
    print(
        f"  recovered vs reference: eta {e['eta']:.4f} vs {r['eta']}, w {e['w']:.4f} vs {r['w']}, "
        f"√δ {math.degrees(math.sqrt(e['delta'])):.3f}° vs {math.degrees(math.sqrt(r['delta'])):.3f}°"
    )
    print(readings_table(json.loads(_native.measure(text))))
    print("  CIEDE2000 fit vs reference: " + ", ".join(f"{g:g}° {d:.3f}" for g, d in _native.delta_e(text, ref)))
    for name, path, s in steps:
        print(f"  {name:<26} {s * 1e3:8.1f} ms  {path}")
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="python -m flakelab", description="Flakelab: metallic and pearlescent paints by appearance.")
    p.add_argument("--version", action="version", version=f"flakelab {_native.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="fit a measurement (CSV or MERL .binary) or multi-angle readings (CxF3 or readings CSV) and write a paint file")
    f.add_argument("measurement")
    f.add_argument("-o", "--output", help="paint file to write (JSON)")
    f.add_argument("--json", action="store_true", help="print the paint JSON on stdout instead of a summary")
    f.add_argument("--eta", type=float, help="fix the binder's refractive index instead of fitting it within the binder limits 1.40–1.60")
    f.add_argument("--flakes", choices=["populations", "single"], default="populations",
                   help="flake orientation distribution: as many populations as the data support (default), or the paper's one lobe")
    f.add_argument("--flake-kind", choices=["auto", "translucent", "opaque"], default="auto",
                   help="flakes of the composition: translucent (pearl, mica; R_eff < 1/2) or opaque (aluminium); auto: translucent where they can hold the paint")
    f.add_argument("--loss", choices=["log", "linear"], default="log", help="error to minimise (default: log)")
    f.add_argument("--drop-invalid", action="store_true", help="skip rows below the horizon instead of rejecting the file")
    f.add_argument("--name", help="paint name (default: the file's stem)")
    f.set_defaults(run=cmd_fit)
    e = sub.add_parser("eval", help="model values of a paint at every valid sample of a measurement")
    e.add_argument("paint")
    e.add_argument("--at", required=True, help="measurement whose geometry to use")
    e.add_argument("-o", "--output", required=True, help="CSV to write")
    e.add_argument("--drop-invalid", action="store_true")
    e.set_defaults(run=cmd_eval)
    m = sub.add_parser("measure", help="instrument readings: multi-angle CIELAB, flop index, gloss units")
    m.add_argument("paint", help="paint file, or preset:NAME")
    m.add_argument("--against", help="a second paint: CIEDE2000 per angle")
    m.add_argument("--json", action="store_true", help="the readings as JSON")
    m.add_argument("--at", metavar="READINGS", help="a readings file (CxF3 or CSV): the paint at its geometries, ΔE00 against its values")
    m.add_argument("--geometries", metavar="NAME", help="a named geometry set (ma-t12, ma-t6, byk-mac, e2194) for --cxf/--csv")
    m.add_argument("--cxf", metavar="OUT.cxf", help="write the paint's readings at --geometries as CxF3 (spectral paints)")
    m.add_argument("--csv", metavar="OUT.csv", help="write the paint's readings at --geometries as a readings CSV")
    m.set_defaults(run=cmd_measure)
    g = sub.add_parser("design", help="set appearance attributes, keeping the others, within the manufacturing limits")
    g.add_argument("paint", help="paint file, or preset:NAME")
    g.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="an attribute (shade_hue, shade_saturation, shade_lightness, gloss_spread, glitter_hue, glitter_saturation, "
                        "glitter_intensity, glitter_spread, sparkle_density, sparkle_size) or shade_hsl=H,S,L / glitter_hsl=H,S,L; repeatable, applied in order")
    g.add_argument("-o", "--output", help="paint file to write")
    g.add_argument("--json", action="store_true", help="print the new paint JSON on stdout")
    g.set_defaults(run=cmd_design)
    mt = sub.add_parser("match", help="the manufacturable paint nearest to a target's readings (CxF3, readings CSV, or a paint file)")
    mt.add_argument("target", help="readings file (.cxf, .csv) or paint file (.json, read at --geometries)")
    mt.add_argument("--from", dest="start", metavar="PAINT", help="start paint file or preset:NAME (default: the fit from the readings, else the nearest preset)")
    mt.add_argument("--geometries", default="ma-t12", metavar="NAME", help="geometry set at which a paint-file target is read (default ma-t12)")
    mt.add_argument("--name", help="paint name (default: the target's name or the file's stem)")
    mt.add_argument("-o", "--output", help="paint file to write")
    mt.add_argument("--json", action="store_true", help="print the paint JSON on stdout")
    mt.set_defaults(run=cmd_match)
    pr = sub.add_parser("presets", help="list the built-in presets, or write one out")
    pr.add_argument("name", nargs="?", help="a preset to print (or write with -o)")
    pr.add_argument("-o", "--output", help="paint file to write the preset to")
    pr.add_argument("--json", action="store_true", help="all presets as JSON")
    pr.set_defaults(run=cmd_presets)
    v = sub.add_parser("preview", help="shade a view's G-buffer (EXR) with a paint by the exact model, as a PNG")
    v.add_argument("gbuffer", help="G-buffer file (flakelab.gbuffer/2 EXR)")
    v.add_argument("paint", help="paint file, or preset:NAME")
    v.add_argument("-o", "--output", required=True, help="PNG to write (Blender's Standard view transform)")
    v.add_argument("--sparkle", action="store_true", help="show the flakes' sparkle where the view is close enough")
    v.add_argument("--exposure", type=float, default=0.0, help="exposure in stops, as Blender's view settings")
    v.set_defaults(run=cmd_preview)
    d = sub.add_parser("demo", help="the main job on built-in data: sample measurement → fit → model")
    d.add_argument("--out", default="out", help="output folder (default: out)")
    d.set_defaults(run=cmd_demo)
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except FlakelabError as err:
        print(f"flakelab: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader (e.g. `| head`) stopped reading: not an error of ours.
        sys.stderr.close()
        return 0
    except OSError as err:
        print(f"flakelab: error: {err}", file=sys.stderr)
        return 2
