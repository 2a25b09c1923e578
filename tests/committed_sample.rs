//! The committed tables against the engine (issue 27's CI comparison): a stratified sample of the
//! survey (a sphere, an ellipsoid, a p < 1 and a p > 1 superellipsoid; the first seed each) is
//! recomputed and compared with its row in the committed ledger `data/ledger/` — at paper scale
//! once that ledger holds the sample, at quick scale until then.
//!
//! - Rows made by this engine: φ_J, z_J and N_c must be identical (the protocol is deterministic
//!   and its bits do not depend on the machine's thread count).
//! - Rows made by another engine (the tables are stale): φ_J within 0.01 and z_J within 0.6 of
//!   the committed row. That is the seed-to-seed scatter of the quick survey (N = 128, two seeds
//!   per shape: |Δφ_J| median 0.005, |Δz_J| at most 0.52): an engine change that moves a packing
//!   by more than another initial condition would is a change of the physics, not of the path.

use std::path::Path;
use superjam::pipeline::catalogue::Entry;
use superjam::pipeline::ledger::{Ledger, Outcome};
use superjam::pipeline::packing_cache::cache_key;
use superjam::pipeline::scale::Scale;
use superjam::pipeline::stage::Context;
use superjam::pipeline::survey::{self, PackingRow};
use superjam::protocol::params::JamParams;
use superjam::protocol::run::pack;

/// A sphere, an ellipsoid, a p < 1 and a p > 1 superball.
fn sample() -> [Entry; 4] {
    [
        Entry::new(1.0, 1.0, 1.0),
        Entry::new(1.0, 0.8, 1.25),
        Entry::new(0.75, 1.0, 1.0),
        Entry::new(1.5, 1.0, 1.0),
    ]
}

#[test]
fn committed_survey_rows_match_the_engine() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ledger_dir = root.join("data").join("ledger");
    // the paper's ledger once it holds the whole sample, else the quick one
    let scale = [Scale::Paper, Scale::Quick]
        .into_iter()
        .find(|s| {
            let l = Ledger::<PackingRow>::open(
                &ledger_dir,
                &format!("survey-{s}"),
                None,
                survey::ROW_LAYOUT,
            )
            .unwrap();
            let rows = l.rows();
            sample().iter().all(|e| {
                rows.iter().any(|(r, _)| {
                    (r.p, r.w1, r.w2, r.n, r.seed) == (e.p, e.w1, e.w2, s.n(), survey::SEED)
                })
            })
        })
        .expect("data/ledger/ holds the sample at quick or paper scale");
    let ledger = Ledger::<PackingRow>::open(
        &ledger_dir,
        &format!("survey-{scale}"),
        None,
        survey::ROW_LAYOUT,
    )
    .unwrap();
    let ctx = Context::new(&std::env::temp_dir(), scale);
    let reqs = survey::requests_with(&ctx, &sample(), 1, JamParams::for_shape).unwrap();
    for (e, req) in sample().iter().zip(&reqs) {
        let key = cache_key(req).unwrap().hex();
        let made = pack(req, |_| {}).unwrap();
        let s = made.summary.as_ref().unwrap();
        match ledger.get(&key) {
            Some(Outcome::Row(row)) => {
                assert_eq!(
                    (s.phi, s.z, s.n_contacts),
                    (row.phi, row.z, row.n_contacts),
                    "{} at {scale}: the committed row of this engine is not reproduced",
                    e.name()
                );
            }
            Some(Outcome::Failure(err)) => {
                panic!(
                    "{} at {scale}: committed as a failure ({err}), made now",
                    e.name()
                )
            }
            None => {
                let mut rows = ledger.rows();
                // the same choice on every run: ordered by engine version
                rows.sort_by(|a, b| a.1.cmp(&b.1));
                let (row, engine) = rows
                    .iter()
                    .rfind(|(r, _)| {
                        (r.p, r.w1, r.w2, r.n, r.seed) == (e.p, e.w1, e.w2, req.n, req.seed)
                    })
                    .expect("the sample row (checked above)");
                eprintln!(
                    "note: {} at {scale}: the committed row is engine {engine}'s, the binary is \
                     {}: compared within the seed scatter; regenerate the tables",
                    e.name(),
                    superjam::ENGINE_VERSION
                );
                assert!(
                    (s.phi - row.phi).abs() <= 0.01 && (s.z - row.z).abs() <= 0.6,
                    "{} at {scale}: φ_J {} z_J {} against the committed {} {} (engine {engine})",
                    e.name(),
                    s.phi,
                    s.z,
                    row.phi,
                    row.z
                );
            }
        }
    }
}
