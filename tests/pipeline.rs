//! The figure pipeline at smoke scale: every stage computes its table and draws its figure, the
//! numbers are locked by insta snapshots (rounded so that they are stable across machines, and
//! exact across reruns since packings are deterministic), shards merged equal one whole run, a
//! plot step never recomputes, and φ_J agrees with the published values.

use superjam::pipeline::batch::Shard;
use superjam::pipeline::scale::Scale;
use superjam::pipeline::stage::{self, Context};
use superjam::pipeline::survey::{self, PackingRow};

fn ctx(dir: &std::path::Path, scale: Scale) -> Context {
    Context::new(dir, scale)
}

/// The survey columns that the snapshots lock, rounded: φ to 1e-4 and z to 1e-3 (far above
/// rounding differences between machines, far below any change of the protocol).
fn digest(rows: &[PackingRow]) -> String {
    // solved axes (Fig. 7's fixed-𝒜 shapes) to 1e-9, far above the rounding of their solver
    let axis = |x: f64| (x * 1e9).round() / 1e9;
    let mut s = String::from("family p w1 w2 n seed phi z n_c n_r n_c_iso confirmed\n");
    for r in rows {
        s.push_str(&format!(
            "{} {} {} {} {} {} {:.4} {:.3} {} {} {} {}\n",
            r.family,
            r.p,
            axis(r.w1),
            axis(r.w2),
            r.n,
            r.seed,
            r.phi,
            r.z,
            r.n_contacts,
            r.n_rattlers,
            r.n_contacts_iso,
            r.confirmed
        ));
    }
    s
}

/// The order columns (Figs. 4 and 13), rounded to 1e-3: the order parameters are smooth in the
/// orientations, which rounding moves by ~1e-12.
fn digest_order(rows: &[PackingRow]) -> String {
    let mut s = String::from("family p w1 w2 seed s2 c4 c4_literal s2_local c4_local\n");
    for r in rows {
        s.push_str(&format!(
            "{} {} {} {} {} {:.3} {:.3} {:.3} {:.3} {:.3}\n",
            r.family, r.p, r.w1, r.w2, r.seed, r.s2, r.c4, r.c4_literal, r.s2_local, r.c4_local
        ));
    }
    s
}

#[test]
fn smoke_stages_compute_plot_and_match_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let c = ctx(dir.path(), Scale::Smoke);
    for s in stage::all() {
        let done = (s.compute)(&c).unwrap();
        assert!(!done.tables.is_empty(), "{}", s.name);
        let figs = (s.plot)(&c).unwrap();
        for f in &figs {
            let len = std::fs::metadata(f).unwrap().len();
            assert!(len > 10_000, "{} is only {len} bytes", f.display());
        }
    }
    for name in ["fig3", "fig5", "fig6", "fig7"] {
        let rows = survey::read_table(&c, name).unwrap();
        assert!(rows
            .iter()
            .all(|r| r.scale == "smoke" && r.n == Scale::Smoke.n()));
        insta::assert_snapshot!(name, digest(&rows));
    }
    let order = survey::read_table(&c, "fig4").unwrap();
    assert_eq!(order, survey::read_table(&c, "fig13").unwrap());
    assert!(order
        .iter()
        .all(|r| (0.0..=1.0).contains(&r.s2) && r.c4 <= 1.0 && r.c4_literal <= 1.0));
    insta::assert_snapshot!("order", digest_order(&order));
    let bins: Vec<superjam::pipeline::figures::fig14::BinRow> =
        superjam::io::files::read_csv(&c.table("fig14")).unwrap();
    let mut k = String::from("family p w1 w2 z finite above infinite median\n");
    for g in survey::groups(&bins) {
        let r = &g[0];
        let mass: f64 = g.iter().map(|b| b.density * (b.bin_hi - b.bin_lo)).sum();
        // the densities integrate to the fraction of finite values inside the range
        let inside = (r.finite - r.above) as f64 / r.finite as f64;
        assert!((mass - inside).abs() < 1e-9, "{mass} vs {inside}");
        k.push_str(&format!(
            "{} {} {} {} {:.3} {} {} {} {:.3}\n",
            r.family, r.p, r.w1, r.w2, r.z, r.finite, r.above, r.infinite, r.median
        ));
    }
    insta::assert_snapshot!("fig14", k);
    let modes: Vec<superjam::pipeline::figures::fig09::ModeRow> =
        superjam::io::files::read_csv(&c.table("fig9")).unwrap();
    let mut m = String::from("family p w1 w2 n_c n_c_iso n_q_perturbation n_q_rank modes\n");
    for g in survey::groups(&modes) {
        let r = &g[0];
        // the paper's claim, by both counts
        assert_eq!(
            r.n_contacts as i64,
            r.n_contacts_iso as i64 - r.n_quartic_rank,
            "{r:?}"
        );
        m.push_str(&format!(
            "{} {} {} {} {} {} {} {} {}\n",
            r.family,
            r.p,
            r.w1,
            r.w2,
            r.n_contacts,
            r.n_contacts_iso,
            r.n_quartic_perturbation,
            r.n_quartic_rank,
            g.len()
        ));
    }
    insta::assert_snapshot!("fig9", m);
    // Figs. 8 and 11: Protocol 2 series and Protocol 1 of the same shapes, and their counts
    let p2: Vec<superjam::pipeline::figures::fig08::ChainRow> =
        superjam::io::files::read_csv(&c.table("fig8")).unwrap();
    assert!(p2.iter().any(|r| r.protocol == 2) && p2.iter().any(|r| r.protocol == 1));
    let mut d8 = String::from("protocol family p w1 w2 n seed mc_sweeps phi z n_c s2 c4\n");
    for r in &p2 {
        assert!(r.confirmed, "{r:?}");
        d8.push_str(&format!(
            "{} {} {} {} {} {} {} {:?} {:.4} {:.3} {} {:.3} {:.3}\n",
            r.protocol,
            r.family,
            r.p,
            r.w1,
            r.w2,
            r.n,
            r.seed,
            r.mc_sweeps,
            r.phi,
            r.z,
            r.n_contacts,
            r.s2,
            r.c4
        ));
    }
    insta::assert_snapshot!("fig8", d8);
    let counts: Vec<superjam::pipeline::figures::fig11::CountRow> =
        superjam::io::files::read_csv(&c.table("fig11")).unwrap();
    assert_eq!(counts.len(), p2.iter().filter(|r| r.protocol == 2).count());
    let mut d11 = String::from("family p mc_sweeps n_c n_c_iso n_q_perturbation n_q_rank\n");
    for r in &counts {
        // the paper's claim for ordered packings too, by the rank count
        assert_eq!(
            r.n_contacts as i64,
            r.n_contacts_iso as i64 - r.n_quartic_rank,
            "{r:?}"
        );
        d11.push_str(&format!(
            "{} {} {} {} {} {} {}\n",
            r.family,
            r.p,
            r.mc_sweeps,
            r.n_contacts,
            r.n_contacts_iso,
            r.n_quartic_perturbation,
            r.n_quartic_rank
        ));
    }
    insta::assert_snapshot!("fig11", d11);
    // Fig. 10: the counts of every survey packing, and which modes the curves follow
    let c10: Vec<superjam::pipeline::figures::fig10::RankRow> =
        superjam::io::files::read_csv(&c.table("fig10")).unwrap();
    let curves: Vec<superjam::pipeline::figures::fig10::CurveRow> =
        superjam::io::files::read_csv(&c.table("fig10_curves")).unwrap();
    let mut d10 = String::from("family p w1 w2 seed n_c n_c_iso n_q_rank holds\n");
    for r in &c10 {
        d10.push_str(&format!(
            "{} {} {} {} {} {} {} {} {}\n",
            r.family,
            r.p,
            r.w1,
            r.w2,
            r.seed,
            r.n_contacts,
            r.n_contacts_iso,
            r.n_quartic_rank,
            r.holds()
        ));
    }
    let mut shown: Vec<(String, usize, bool)> = curves
        .iter()
        .map(|r| (r.packing.clone(), r.mode, r.quartic))
        .collect();
    shown.dedup();
    assert!(
        shown.iter().any(|s| s.2) && shown.iter().any(|s| !s.2),
        "{shown:?}"
    );
    for (packing, mode, quartic) in shown {
        d10.push_str(&format!("{packing} mode {mode} quartic {quartic}\n"));
    }
    insta::assert_snapshot!("fig10", d10);
    let lit = std::fs::read_to_string(c.table("fig3_literature")).unwrap();
    insta::assert_snapshot!("fig3_literature", lit);
    // Fig. 12: the catalogue and its curves, rounded
    let cat = std::fs::read_to_string(c.table("fig12")).unwrap();
    let lines = cat.lines().count() - 1;
    assert!(lines > 200, "{lines} catalogue shapes");
    let shapes: Vec<superjam::pipeline::figures::fig12::ShapeRow> =
        superjam::io::files::read_csv(&c.table("fig12")).unwrap();
    let digest12: String = shapes
        .iter()
        .map(|s| {
            format!(
                "{} {} {} {} {:.6} {:.4} {}\n",
                s.family, s.p, s.w1, s.w2, s.asphericity, s.beta, s.scales
            )
        })
        .collect();
    insta::assert_snapshot!("fig12", digest12);

    // Figs. 2, 4(b, c) and 8(b): the rendered panels' packings and the pictures, locked by
    // their numbers and by each picture's covered fraction and mean colour.
    let mut dp = String::from("table panel protocol p w1 w2 n seed mc_sweeps phi z s2 c4 color\n");
    for table in ["fig2", "fig4_panels", "fig8_panels"] {
        let rows: Vec<superjam::pipeline::figures::gallery::PanelRow> =
            superjam::io::files::read_csv(&c.table(table)).unwrap();
        for r in &rows {
            let packing = superjam::io::Packing::read(c.data_dir.join(&r.packing)).unwrap();
            assert_eq!(packing.n, r.n);
            dp.push_str(&format!(
                "{table} {} {} {} {} {} {} {} {:?} {:.4} {:.3} {:.3} {:.3} {:?}\n",
                r.panel,
                r.protocol,
                r.p,
                r.w1,
                r.w2,
                r.n,
                r.seed,
                r.mc_sweeps,
                r.phi,
                r.z,
                r.s2,
                r.c4,
                r.color
            ));
        }
        let png = image::open(c.figures_dir.join(format!("{table}.png")))
            .unwrap()
            .to_rgb8();
        let px = png.pixels().count() as f64;
        let covered = png.pixels().filter(|p| p.0 != [255, 255, 255]).count() as f64 / px;
        let mean = [0, 1, 2].map(|k| png.pixels().map(|p| p.0[k] as f64).sum::<f64>() / px);
        dp.push_str(&format!(
            "{table}.png {}x{} covered {covered:.3} mean rgb {:.0} {:.0} {:.0}\n",
            png.width(),
            png.height(),
            mean[0],
            mean[1],
            mean[2]
        ));
    }
    insta::assert_snapshot!("panels", dp);

    // a plot step reads only the tables: with the cache gone it still draws
    std::fs::remove_dir_all(c.cache.root()).unwrap();
    for s in stage::all() {
        (s.plot)(&c).unwrap();
    }
}

/// Shards run into separate caches and merged give the same table as one whole run, and
/// the merged cache answers every request (nothing is computed again).
#[test]
fn shards_merged_equal_one_whole_run() {
    let whole = tempfile::tempdir().unwrap();
    let w = ctx(whole.path(), Scale::Smoke);
    let fig5 = stage::find("fig5").unwrap();
    (fig5.compute)(&w).unwrap();
    // every column but the wall time, which differs between runs of one packing
    let table = |c: &Context| -> Vec<PackingRow> {
        let mut rows = survey::read_table(c, "fig5").unwrap();
        rows.iter_mut().for_each(|r| r.wall_s = 0.0);
        rows
    };
    let whole_table = table(&w);

    let parts = tempfile::tempdir().unwrap();
    let reqs = survey::requests(&w, &superjam::pipeline::catalogue::smoke()).unwrap();
    let keys: Vec<_> = reqs
        .iter()
        .map(|r| superjam::pipeline::packing_cache::cache_key(r).unwrap())
        .collect();
    // The split follows the cache keys, which change with the engine version: take the fewest
    // shards of which none owns the whole and at least two own a part (a real split; a shard
    // that owns nothing must then compute nothing). Shards take keys by hash modulo their count,
    // so with 6 requests all of them fall in one shard of n with probability n^-5.
    let owned = |shard: &Shard| keys.iter().filter(|k| shard.owns(k)).count();
    let n = (2..=16)
        .find(|&n| {
            let parts: Vec<usize> = (0..n)
                .map(|index| owned(&Shard { index, count: n }))
                .collect();
            parts.iter().all(|&o| o < reqs.len()) && parts.iter().filter(|&&o| o > 0).count() >= 2
        })
        .expect("some shard count splits the smoke requests");
    let mut computed = 0;
    let mut mines = vec![];
    for k in 1..=n {
        let mut c = ctx(&parts.path().join(format!("shard{k}")), Scale::Smoke);
        let shard = format!("{k}/{n}").parse::<Shard>().unwrap();
        let mine = owned(&shard);
        mines.push(mine);
        c.shard = Some(shard);
        let done = (fig5.compute)(&c).unwrap();
        let b = done.batch.unwrap();
        computed += b.computed;
        assert_eq!(
            (b.computed, b.skipped),
            (mine, reqs.len() - mine),
            "shard {k}/{n}"
        );
        assert!(done.tables.is_empty(), "a partial shard wrote a table");
    }
    assert_eq!(computed, reqs.len());
    let merged = ctx(&parts.path().join("merged"), Scale::Smoke);
    for (k, mine) in (1..=n).zip(mines) {
        if mine == 0 {
            // it computed nothing and made no cache
            continue;
        }
        let src = superjam::io::Cache::new(parts.path().join(format!("shard{k}/data/cache")));
        let s = merged.cache.merge_from(&src).unwrap();
        assert_eq!((s.conflicts, s.corrupt), (0, 0));
    }
    let done = (fig5.compute)(&merged).unwrap();
    assert_eq!(done.batch.unwrap().computed, 0);
    assert_eq!(table(&merged), whole_table);
}

/// A packing the protocol cannot make (here: a step budget of 1) does not stop the stage: the
/// table holds the others, `<name>_failures.csv` lists it with the protocol's error, the failure
/// is recorded in the cache (the protocol is deterministic: the next stage or run that asks does
/// not recompute it), and a run without failures removes the list.
#[test]
fn failed_packings_are_listed_not_tabulated() {
    use superjam::protocol::params::JamParams;
    let dir = tempfile::tempdir().unwrap();
    let c = ctx(dir.path(), Scale::Smoke);
    let sphere = [superjam::pipeline::catalogue::Entry::new(1.0, 1.0, 1.0)];
    let good = survey::requests_with(&c, &sphere, 1, JamParams::for_shape).unwrap();
    let mut bad = good.clone();
    bad[0].params.compression.max_steps = 1;
    bad[0].seed += 1;
    let reqs: Vec<_> = good.iter().chain(&bad).cloned().collect();
    let count = |packings: &[Option<superjam::io::Packing>]| {
        Ok(vec![survey::Failure {
            p: 0.0,
            a: 0.0,
            b: 0.0,
            c: 0.0,
            n: packings.iter().flatten().count(),
            seed: 0,
            error: String::new(),
        }])
    };
    let done = survey::measure_table(&c, "probe", &reqs, count).unwrap();
    let b = done.batch.unwrap();
    assert_eq!((b.computed, b.failed), (1, 1));
    let rows: Vec<survey::Failure> = superjam::io::files::read_csv(&c.table("probe")).unwrap();
    assert_eq!(
        rows[0].n, 1,
        "the table sees only the packing that was made"
    );
    let failures = survey::read_failures(&c, "probe").unwrap();
    assert_eq!(failures.len(), 1);
    assert_eq!(failures[0].seed, bad[0].seed);
    assert!(failures[0].error.contains("step"), "{}", failures[0].error);
    // recorded: the next run computes nothing and lists it again; the list goes once nothing fails
    let again = survey::measure_table(&c, "probe", &reqs, count)
        .unwrap()
        .batch
        .unwrap();
    assert_eq!((again.computed, again.cached, again.failed), (0, 2, 1));
    assert_eq!(
        survey::read_failures(&c, "probe").unwrap()[0].error,
        failures[0].error
    );
    survey::measure_table(&c, "probe", &good, count).unwrap();
    assert!(survey::read_failures(&c, "probe").unwrap().is_empty());
    assert!(!survey::failures_path(&c, "probe").exists());
}

/// The survey's ledger is the durable record of a production: with the packing cache gone (a
/// fresh machine) a rerun computes nothing and writes the same table; a ledger line cut short
/// by an interrupted write is recomputed, to the same row.
#[test]
fn the_ledger_resumes_a_survey_without_the_cache() {
    let dir = tempfile::tempdir().unwrap();
    let c = ctx(dir.path(), Scale::Smoke);
    let entries = &superjam::pipeline::catalogue::smoke()[..2];
    let first = survey::compute_table(&c, "probe", entries).unwrap();
    assert_eq!(
        first.batch.unwrap().computed,
        2 * Scale::Smoke.seeds() as usize
    );
    let table = std::fs::read_to_string(c.table("probe")).unwrap();
    std::fs::remove_dir_all(dir.path().join("data/cache")).unwrap();
    let again = survey::compute_table(&c, "probe", entries).unwrap();
    assert_eq!(again.batch.unwrap().computed, 0);
    assert_eq!(std::fs::read_to_string(c.table("probe")).unwrap(), table);
    let ledger = c.ledger_dir().join("survey-smoke.jsonl");
    let text = std::fs::read_to_string(&ledger).unwrap();
    std::fs::write(&ledger, &text[..text.len() - 10]).unwrap();
    let cut = survey::compute_table(&c, "probe", entries).unwrap();
    assert_eq!(cut.batch.unwrap().computed, 1);
    let strip = |t: &str| -> Vec<String> {
        // wall_s differs between the runs; every other field must agree
        t.lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                [&f[..20], &f[21..]].concat().join(",")
            })
            .collect()
    };
    let now = std::fs::read_to_string(c.table("probe")).unwrap();
    assert_eq!(strip(&now), strip(&table));
}
