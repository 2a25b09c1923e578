//! Studies built on the engine: the figure stages of the paper and the contact-solver charts.
//!
//! - [`scale`]: smoke, quick and paper runs; [`catalogue`]: the shapes; [`packing_cache`]: a
//!   request through the cache; [`batch`]: packings through the cache, in parallel and in shards; [`survey`]: the Protocol 1 table behind
//!   Figs. 3, 5 and 6; [`stage`]: the stage registry; [`figures`]: one file per figure;
//!   [`literature`]: published values; [`paper_report`]: the reproduction report in `paper/`.
//! - [`contact_stability`], [`contact_speed`]: the contact solver's stability sweep and
//!   speed–accuracy chart; [`pack_speed`]: the Protocol 1 benchmark set (one core per packing).

pub mod batch;
pub mod catalogue;
pub mod contact_speed;
pub mod contact_stability;
pub mod figures;
pub mod ledger;
pub mod literature;
pub mod pack_speed;
pub mod packing_cache;
pub mod paper_report;
pub mod scale;
pub mod stage;
pub mod survey;
