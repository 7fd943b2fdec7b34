"""Issue 16: the tables of docs/studies/auto_search.md, recomputed from the JSON lines of the studies.

Training (FAUST_r shapes 0-79, benchmarks/results/auto_*): how each default of the hypothesis
search was chosen. Test (shapes 80-99, auto_bench_test.py records): search off vs on over the pairs
measured so far. Prints Markdown. Errors are x10^-3 (geodesic, sqrt(area) units); a failure is a
pair whose mean error is above 50.

    python benchmarks/auto_report.py [--train] [--test] [--results DIR] [--test-files F.jsonl ...]
                                     [--write-docs docs/studies/auto_search.md]

Without ``--test-files`` the test records are every ``auto_test190*.jsonl`` under ``--results``
(a pair found in several files counts once: the first file's record).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
FAIL = 0.05


def jsonl(path: Path) -> list[dict]:
    """The records of a JSON-lines file (a line cut by a running writer is skipped)."""
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def table(head: list[str], rows: list[list]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def stats(errors) -> tuple[str, str, str]:
    """Mean, median (x1e-3) and the count above 50 of per-pair errors."""
    e = np.asarray(list(errors), float)
    return f"{e.mean() * 1e3:.1f}", f"{np.median(e) * 1e3:.1f}", str(int((e > FAIL).sum()))


# --------------------------------------------------------------------------------------------
# training
# --------------------------------------------------------------------------------------------

POOLS = {
    "plain fit only": lambda h: h["kind"] == "fit",
    "3 plain fits (orientation +1, -1, off)": lambda h: h["kind"].startswith("fit"),
    "32 sign priors": lambda h: h["kind"] == "prior",
    "plain fit + 32 sign priors (default)": lambda h: h["kind"] in ("prior", "fit"),
    "every hypothesis (67)": lambda h: True,
}


def rank_value(hs: list[dict], rule: str, gate: float | None) -> np.ndarray:
    """Lower is better: one score, or ``emb+lap`` (each divided by its median over the pool, as
    :func:`corrkit.hypotheses.coarse_rank`); ``gate`` ranks candidates below it last."""
    g = lambda key: np.array([h[key] for h in hs], float)  # noqa: E731
    if rule == "emb+lap":
        v = g("embedding") / max(np.median(g("embedding")), 1e-300) + g("laplacian") / max(
            np.median(g("laplacian")), 1e-300)
    elif rule in ("orientation", "coverage"):
        v = -g(rule)
    else:
        v = g(rule)
    if gate is not None:
        ok = g("orientation") >= gate
        if ok.any():
            v = np.where(ok, v, v + np.abs(v).max() + 1.0)
    return v


def select_coarse(recs: list[dict], pool, rule: str, gate: float | None, err: str = "e1") -> tuple[list, list]:
    """Per pair: the coarse error of the selected hypothesis and the best one (oracle)."""
    sel, orc = [], []
    for r in recs:
        hs = [h for h in r["hyps"] if pool(h)]
        sel.append(hs[int(np.argmin(rank_value(hs, rule, gate)))][err])
        orc.append(min(h[err] for h in hs))
    return sel, orc


def gt_structure() -> str:
    """How many training pairs have a ground-truth functional map whose first K rows peak on the diagonal."""
    path = RESULTS / "auto_gt_structure_k12.json"
    rows = json.loads(path.read_text())
    out = []
    for upto in (4, 5, 6, 7, 8, 10, 12):
        ok = sum(r["arg"][:upto] == list(range(upto)) for r in rows)
        ok_x = sum(r["arg"][:upto] == list(range(upto)) for r in rows if r["cross"])
        out.append([upto, f"{ok}/{len(rows)}", f"{ok_x}/{sum(r['cross'] for r in rows)}"])
    return (f"Ground-truth functional maps ({path.name}): first K eigenfunctions matched one to one (up to sign)\n\n"
            + table(["K", "pairs", "cross-subject pairs"], out))


def study_r1() -> str:
    """Pools x selection rules on the 120 round-1 training pairs (coarse errors)."""
    recs = jsonl(RESULTS / "auto_study_r1.jsonl")
    n_cross = sum(r["cross"] for r in recs)
    out = [f"Round 1 (auto_study_r1.jsonl): {len(recs)} training pairs ({len(recs) - n_cross} within a subject, "
           f"{n_cross} across), each hypothesis refined by coarse ZoomOut on 500 samples (30 -> 50, step 5); "
           "error of the coarse map, x10^-3\n"]
    rows = []
    plain = [r["hyps"][0]["e0"] for r in recs]
    rows.append(["plain fit, before the coarse refinement", "-", *stats(plain), "-", "-"])
    for pname, pool in POOLS.items():
        rules = [("emb+lap", 0.6)] if pname.startswith("plain fit only") else [
            ("embedding", None), ("laplacian", None), ("distortion", None), ("cycle", None), ("orientation", None),
            ("emb+lap", None), ("emb+lap", 0.5), ("emb+lap", 0.6), ("emb+lap", 0.7)]
        for rule, gate in rules:
            sel, orc = select_coarse(recs, pool, rule, gate)
            label = rule + ("" if gate is None else f", orientation >= {gate}")
            if pname.startswith("plain fit only"):
                label = "-"
            rows.append([pname, label, *stats(sel), f"{np.mean(orc) * 1e3:.1f}", int((np.array(orc) > FAIL).sum())])
    out.append(table(["pool", "selection rule", "mean", "median", "> 50", "oracle mean", "oracle > 50"], rows))
    # the default, within and across subjects
    pool = POOLS["plain fit + 32 sign priors (default)"]
    rows = []
    for name, sub in (("within a subject", [r for r in recs if not r["cross"]]),
                      ("across subjects", [r for r in recs if r["cross"]])):
        sel, orc = select_coarse(sub, pool, "emb+lap", 0.6)
        fit = [r["hyps"][0]["e1"] for r in sub]
        rows.append([name, len(sub), *stats(fit), *stats(sel), *stats(orc)])
    out.append("\nThe default (plain fit + 32 sign priors, emb+lap, orientation >= 0.6), coarse errors\n")
    out.append(table(["pairs", "n", "plain fit mean", "median", "> 50", "selected mean", "median", "> 50",
                      "oracle mean", "median", "> 50"], rows))
    sel, _ = select_coarse(recs, pool, "emb+lap", 0.6)
    fails = [(r["pair"], s) for r, s in zip(recs, sel, strict=True) if s > FAIL]
    sym = {tuple(r["pair"]): r for r in recs}
    desc = []
    for p, s in fails:
        r = sym[tuple(p)]
        hs = [h for h in r["hyps"] if pool(h)]
        h = hs[int(np.argmin(rank_value(hs, "emb+lap", 0.6)))]
        b = min(hs, key=lambda x: x["e1"])
        desc.append([f"{p[0]}-{p[1]}", f"{s * 1e3:.0f}", f"{h['sym1'] * 1e3:.0f}", reason(s, h["sym1"]),
                     f"{h['orientation']:.2f}", f"{h['embedding']:.2f}", f"{b['e1'] * 1e3:.0f}",
                     f"{b['orientation']:.2f}", f"{b['embedding']:.2f}"])
    out.append("\nTraining pairs the default still leaves above 50 after the coarse stage\n")
    out.append(table(["pair", "error", "vs mirrored gt", "reason", "orientation", "embedding", "best hypothesis: error",
                      "orientation", "embedding"], desc) if desc else "none")
    return "\n".join(out)


def study_r2() -> str:
    """Prior weight 3 vs 10 and the coarse depth (k_end 40, 50, 60) on the round-2 pairs."""
    recs = jsonl(RESULTS / "auto_study_r2.jsonl")
    rows = []
    for kind in ("prior3", "prior10"):
        for level in ("40", "50", "60"):
            sel, orc = [], []
            for r in recs:
                hs = [h for h in r["hyps"] if h["kind"] in (kind, "fit")]
                flat = [{**h[level], "kind": h["kind"]} for h in hs]
                sel.append(flat[int(np.argmin(rank_value(flat, "emb+lap", 0.6)))]["e"])
                orc.append(min(h["e"] for h in flat))
            rows.append([kind.replace("prior", "w_prior = "), level, *stats(sel), f"{np.mean(orc) * 1e3:.1f}"])
    return (f"Round 2 (auto_study_r2.jsonl): {len(recs)} training pairs (all within a subject); plain fit + 32 "
            "sign priors, emb+lap with orientation >= 0.6, error on every 10th ground-truth line\n\n"
            + table(["prior weight", "k_end", "mean", "median", "> 50", "oracle mean"], rows))


def finalists() -> str:
    """Deeper coarse refinements (to k = 70, 100; 500 or 2000 samples) and fully refined finalists."""
    out = []
    rows = []
    for fname, samples in (("auto_finalists_r1.jsonl", 500), ("auto_finalists_r1_s2000.jsonl", 2000)):
        recs = jsonl(RESULTS / fname)
        first = [r["finalists"][0]["50"]["e"] for r in recs]
        rows.append([samples, "k = 50, round-1 first choice", *stats(first)])
        for level in ("70", "100"):
            sel = []
            for r in recs:
                flat = [f[level] for f in r["finalists"]]
                sel.append(flat[int(np.argmin(rank_value(flat, "emb+lap", 0.6)))]["e"])
            rows.append([samples, f"k = {level}, re-ranked among the top 4", *stats(sel)])
        orc = [min(f["100"]["e"] for f in r["finalists"]) for r in recs]
        rows.append([samples, "oracle among the top 4 at k = 100", *stats(orc)])
    out.append("Finalists (auto_finalists_r1*.jsonl): the round-1 top 4 sign priors refined further on the samples; "
               f"{len(recs)} training pairs\n")
    out.append(table(["samples", "selection", "mean", "median", "> 50"], rows))
    recs = jsonl(RESULTS / "auto_finalists_ifm_r1.jsonl")
    rows = [["round-1 first choice", *stats(r["finalists"][0]["e"] for r in recs)],
            ["oracle among the top 3", *stats(min(f["e"] for f in r["finalists"]) for r in recs)]]
    for key, sign in (("smooth", 1), ("energy", 1), ("coverage", -1)):
        rows.append([f"lowest {key if sign > 0 else '-' + key} among the top 3",
                     *stats(min(r["finalists"][:3], key=lambda f: sign * f[key])["e"] for r in recs)])
    out.append(f"\nFinalists refined by IFM* (auto_finalists_ifm_r1.jsonl): {len(recs)} training pairs, top 3 sign "
               "priors each\n")
    out.append(table(["final map", "mean", "median", "> 50"], rows))
    return "\n".join(out)


def train_final() -> str:
    """The product's search end to end on the training pairs done (auto_train_final.jsonl)."""
    recs = jsonl(RESULTS / "auto_train_final.jsonl")
    keys = ["fit/zoomout*", "sel/zoomout*", "fit/ifm*", "sel/ifm*", "sel_C1/ifm*"]
    rows = [[k, *stats(r["results"][k]["e"] for r in recs if k in r["results"])] for k in keys]
    return (f"End to end (auto_train_final.jsonl): {len(recs)} of 120 training pairs (the run was cut short)\n\n"
            + table(["initial map / refiner", "mean", "median", "> 50"], rows))


# --------------------------------------------------------------------------------------------
# test
# --------------------------------------------------------------------------------------------

METHODS = [("init", "initial map"), ("zoomout:samples=500", "ZoomOut\\*"), ("ifm:samples=500", "IFM\\*")]
GROUPS = {"all measured": lambda i, j: True, "within 80-89": lambda i, j: j < 90,
          "within 90-99": lambda i, j: i >= 90, "across": lambda i, j: i < 90 <= j}
TOTAL = {"all measured": 190, "within 80-89": 45, "within 90-99": 45, "across": 100}


def test_records(files: list[Path]) -> tuple[list[dict], list[str]]:
    """The test records of ``files``, one per pair, and a line per file with its count."""
    seen, recs, notes = set(), [], []
    for f in files:
        rs = jsonl(f)
        notes.append(f"`{f.name}` ({len(rs)} pairs)")
        for r in rs:
            p = tuple(r["pair"])
            if p not in seen:
                seen.add(p)
                recs.append(r)
    return recs, notes


def reason(mean: float, sym: float) -> str:
    """Why a map is wrong, from its error ``mean`` and its error ``sym`` against the mirrored ground truth.

    ``symmetric flip``: nearer the mirrored ground truth than the true one and within 150 of it
    (``clean`` when within 50); else ``scrambled`` when the error is at least 100, and
    ``inaccurate`` (an error between 50 and 100, the right orientation) otherwise.
    """
    if sym < mean and sym <= 3 * FAIL:
        return "symmetric flip" + (" (clean)" if sym <= FAIL else "")
    return "scrambled" if mean >= 2 * FAIL else "inaccurate"


def test_report(files: list[Path]) -> str:
    """Search off vs on over the measured test pairs, the pairs still wrong, and the issue's targets."""
    recs, notes = test_records(files)
    n_across = sum(r["cross"] for r in recs)
    out = [f"**{len(recs)} of 190 test pairs measured** ({n_across} of the 100 across subjects); files: "
           + "; ".join(notes) + "."]
    if len(recs) < 190:
        out.append("The pairs run in a fixed order, the easier within-subject pairs first, so the figures over the "
                   "pairs measured so far are not comparable with the issue's 190-pair figures (initial map "
                   "125.7 / ZoomOut\\* 61.1 / IFM\\* 54.1 mean; 139 / 61 / 33 pairs above 50).")
    for gname, g in GROUPS.items():
        sub = [r for r in recs if g(*r["pair"])]
        if not sub:
            out.append(f"\n**{gname}: 0 of {TOTAL[gname]} pairs measured**")
            continue
        rows = []
        for m, label in METHODS:
            for config, cname in (("off", "off"), ("search", "on")):
                rows.append([label, cname, *stats(r["settings"][config]["methods"][m]["mean"] for r in sub)])
        out.append(f"\n**{gname}: {len(sub)} of {TOTAL[gname]} pairs**\n")
        if len(sub) < TOTAL[gname] and gname != "all measured":
            src, tgt = sorted({r["pair"][0] for r in sub}), sorted({r["pair"][1] for r in sub})
            out.append(f"Measured so far: sources {', '.join(map(str, src))}; targets {', '.join(map(str, tgt))}"
                       + (" (not a random sample of the group)" if len(tgt) < 5 or len(src) < 5 else "") + ".\n")
        out.append(table(["method", "search", "mean", "median", "> 50"], rows))
    across = [r for r in recs if r["cross"]]
    if across:
        rows = []
        for r in across:
            o, s = r["settings"]["off"]["methods"], r["settings"]["search"]["methods"]
            rows.append([f"{r['pair'][0]}-{r['pair'][1]}", *(f"{o[m]['mean'] * 1e3:.0f} → {s[m]['mean'] * 1e3:.0f}"
                                                            for m, _ in METHODS),
                         r["settings"]["search"]["search"]["label"]])
        out.append("\n**Across subjects, per pair** (search off → on)\n")
        out.append(table(["pair", *(label for _, label in METHODS), "selected"], rows))
    t = np.array([sum(r["settings"]["search"]["search"]["timings"].values()) for r in recs])
    out.append(f"\nThe search's own stages per test pair (sign fits + coarse refinements, wall seconds on the shared "
               f"machine): median {np.median(t):.2f} s, range {t.min():.2f}-{t.max():.2f} s.")
    worse = []
    for r in recs:
        for m, label in METHODS[1:]:
            o, s = (r["settings"][c]["methods"][m]["mean"] for c in ("off", "search"))
            worse.append((s - o, f"{r['pair'][0]}-{r['pair'][1]}", label, f"{o * 1e3:.1f} → {s * 1e3:.1f}"))
    worse.sort(reverse=True)
    out.append("\n**Largest changes for the worse with the search** (ZoomOut\\*, IFM\\*)\n")
    out.append(table(["pair", "method", "off → on", "change"],
                     [[p, lab, ch, f"{d * 1e3:+.1f}"] for d, p, lab, ch in worse[:5]]))
    fixed = [r for r in recs if any(r["settings"]["off"]["methods"][m]["mean"] > FAIL for m, _ in METHODS[1:])]
    rows = []
    for r in fixed:
        row = [f"{r['pair'][0]}-{r['pair'][1]}"]
        for m, _ in METHODS[1:]:
            o, s = r["settings"]["off"]["methods"][m], r["settings"]["search"]["methods"][m]
            why = f" ({reason(o['mean'], o['sym_mean'])})" if o["mean"] > FAIL else ""
            row.append(f"{o['mean'] * 1e3:.0f}{why} → {s['mean'] * 1e3:.0f}")
        rows.append(row)
    out.append(f"\n**Pairs above 50 without the search** ({len(fixed)}; ZoomOut\\* or IFM\\*), off → on\n")
    out.append(table(["pair", "ZoomOut\\*", "IFM\\*"], rows) if rows else "none")
    rows = []
    for m, label in METHODS[1:]:
        o = np.array([r["settings"]["off"]["methods"][m]["mean"] > FAIL for r in recs])
        w = np.array([r["settings"]["search"]["methods"][m]["mean"] > FAIL for r in recs])
        rows.append([label, int(o.sum()), int((o & ~w).sum()), int((o & w).sum()), int((~o & w).sum()), int(w.sum())])
    out.append("\n**Failures without and with the search**\n")
    out.append(table(["method", "off", "repaired", "still wrong", "made wrong by the search", "on"], rows))
    wrong = []
    for r in recs:
        for m, label in METHODS[1:]:
            s = r["settings"]["search"]["methods"][m]
            if s["mean"] > FAIL:
                o = r["settings"]["off"]["methods"][m]["mean"]
                wrong.append([f"{r['pair'][0]}-{r['pair'][1]}", label, f"{s['mean'] * 1e3:.0f}",
                              f"{s['sym_mean'] * 1e3:.0f}", reason(s["mean"], s["sym_mean"]), f"{o * 1e3:.0f}",
                              r["settings"]["search"]["search"]["label"]])
    out.append("\n**Pairs still above 50 with the search** (ZoomOut\\*, IFM\\*)\n")
    out.append(table(["pair", "method", "error", "vs mirrored gt", "reason", "search off", "selected"], wrong)
               if wrong else "none")
    out.append("\n" + targets(recs))
    return "\n".join(out)


def targets(recs: list[dict]) -> str:
    """The issue's Done-means figures over the measured pairs, each marked met / missed / not measured."""
    n = len(recs)
    ifm = np.array([r["settings"]["search"]["methods"]["ifm:samples=500"]["mean"] for r in recs])
    zo = np.array([r["settings"]["search"]["methods"]["zoomout:samples=500"]["mean"] for r in recs])
    w80 = [r for r in recs if r["pair"][1] < 90]
    f80 = sum(r["settings"]["search"]["methods"]["ifm:samples=500"]["mean"] > FAIL for r in w80)
    z80 = sum(r["settings"]["search"]["methods"]["zoomout:samples=500"]["mean"] > FAIL for r in w80)
    r8788 = next((r for r in recs if tuple(r["pair"]) == (87, 88)), None)
    part = "" if n == 190 else f" (so far: {n} of 190 pairs)"

    def mark(ok: bool, complete: bool) -> str:
        if not complete:
            return f"not measured on all pairs; {'met' if ok else 'missed'} on the {n} measured"
        return "met" if ok else "missed"

    rows = [
        ["190 test pairs, ZoomOut\\* and IFM\\*, search off and on", "met" if n == 190 else "not measured (partly)",
         f"{n} of 190 pairs measured; full IFM not run"],
        ["IFM\\* pairs > 50: at most 2 % (today 17 %)" + part, mark((ifm > FAIL).mean() <= 0.02, n == 190),
         f"{(ifm > FAIL).sum()}/{n} = {100 * (ifm > FAIL).mean():.1f} %"],
        ["ZoomOut\\* pairs > 50: at most 2 %" + part, mark((zo > FAIL).mean() <= 0.02, n == 190),
         f"{(zo > FAIL).sum()}/{n} = {100 * (zo > FAIL).mean():.1f} %"],
        ["IFM\\* mean <= 20 (today 54.1)" + part, mark(ifm.mean() <= 0.020, n == 190), f"{ifm.mean() * 1e3:.1f}"],
        ["the 45 pairs among 80-89: 0 failures (IFM\\*; full IFM not run)",
         mark(f80 == 0, len(w80) == 45), f"IFM\\* {f80}, ZoomOut\\* {z80} failures over {len(w80)} of 45 pairs"],
        ["87-88 (before: initial map 169, full IFM failed)", "not measured" if r8788 is None else mark(
            r8788["settings"]["search"]["methods"]["ifm:samples=500"]["mean"] <= FAIL, True),
         "not measured yet" if r8788 is None else "IFM\\* {:.0f}, ZoomOut\\* {:.0f}, initial map {:.0f}".format(
             *(r8788["settings"]["search"]["methods"][m]["mean"] * 1e3 for m, _ in METHODS[::-1]))],
    ]
    return "**Targets of issue 16 measured on the test pairs**\n\n" + table(["target", "status", "figure"], rows)


START, END = "<!-- test-tables:start -->", "<!-- test-tables:end -->"


def write_into(page: Path, text: str) -> None:
    """Replace the text between the test-table markers of ``page`` (atomically)."""
    from corrkit.atomicio import write_text

    doc = page.read_text()
    a, b = doc.index(START) + len(START), doc.index(END)
    write_text(page, doc[:a] + "\n" + text + "\n" + doc[b:])


def main() -> None:
    """Print the training and/or test tables."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--test", action="store_true")
    ap.add_argument("--results", type=Path, default=RESULTS, help="folder of the test records")
    ap.add_argument("--test-files", type=Path, nargs="*")
    ap.add_argument("--write-docs", type=Path,
                    help="also put the test tables into this page (docs/studies/auto_search.md)")
    args = ap.parse_args()
    both = not (args.train or args.test)
    if args.train or both:
        for part in (gt_structure, study_r1, study_r2, finalists, train_final):
            print(part() + "\n")
        print("Added time (auto_search_time.log)\n\n```\n" + (RESULTS / "auto_search_time.log").read_text() + "```\n")
    if args.test or both:
        files = args.test_files or sorted(args.results.glob("auto_test190*.jsonl"))
        text = test_report(files)
        print(text)
        if args.write_docs:
            write_into(args.write_docs, text)


if __name__ == "__main__":
    main()
