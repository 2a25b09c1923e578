//! Packing requests (Protocol 1 or 2) through the content-addressed cache ([`crate::io::Cache`]): the key of
//! a request (every input, and the engine version), and its outcome stored under it, a packing
//! or the protocol's error.

use crate::io::{Cache, CacheError, CacheKey, Packing};
use crate::protocol::compress::Progress;
use crate::protocol::run::{pack_in, PackError, PackRequest};
use crate::protocol::thermal::ThermalError;

/// Why a request through the cache gave no packing.
#[derive(Debug, thiserror::Error)]
pub enum CachedError {
    #[error(transparent)]
    Pack(#[from] PackError),
    #[error(transparent)]
    Cache(#[from] CacheError),
    /// The protocol's error, recorded by an earlier run.
    #[error("{0} (recorded in the cache by an earlier run of this engine version)")]
    Recorded(String),
}

/// The cache key of a request (inputs and engine version).
pub fn cache_key(req: &PackRequest) -> Result<CacheKey, CacheError> {
    CacheKey::new(&format!("{}-packing", req.protocol_name()), req)
}

/// The cache key under which a request's failure is recorded.
pub fn failure_key(req: &PackRequest) -> Result<CacheKey, CacheError> {
    CacheKey::new(&format!("{}-failure", req.protocol_name()), req)
}

/// What the cache holds for a request.
#[derive(Debug)]
pub enum Cached {
    Packing(Box<Packing>),
    /// The protocol's error from an earlier run.
    Failure(String),
    Miss,
}

/// Looks a request up: its packing, else its recorded failure.
pub fn lookup(cache: &Cache, req: &PackRequest) -> Result<Cached, CacheError> {
    if let Some(p) = cache.get::<Packing>(&cache_key(req)?)? {
        return Ok(Cached::Packing(Box::new(p)));
    }
    Ok(match cache.get::<String>(&failure_key(req)?)? {
        Some(e) => Cached::Failure(e),
        None => Cached::Miss,
    })
}

/// Runs the request and stores its outcome: the packing, or the protocol's error. The protocol
/// is deterministic (the same inputs and engine fail the same way), so a failure is a result
/// like a packing: recorded once, not recomputed by every stage that asks; a new engine version
/// has new keys and tries again.
pub fn pack_and_store(
    cache: &Cache,
    req: &PackRequest,
    progress: impl FnMut(&Progress),
) -> Result<Packing, CachedError> {
    match pack_in(req, Some(cache), progress) {
        Ok(p) => {
            cache.put(&cache_key(req)?, &p)?;
            Ok(p)
        }
        Err(PackError::Protocol(e)) => {
            cache.put(&failure_key(req)?, &e.to_string())?;
            Err(PackError::Protocol(e).into())
        }
        // the chain's own cache failed: an error of the cache, not a result
        Err(PackError::Thermal(ThermalError::Cache(e))) => Err(e.into()),
        // the thermalised start could not be made (φ_i above jamming, …): deterministic
        Err(PackError::Thermal(e)) => {
            cache.put(&failure_key(req)?, &e.to_string())?;
            Err(PackError::Thermal(e).into())
        }
        Err(e) => Err(e.into()),
    }
}

/// `pack` through the cache: returns the packing and whether it came from the cache.
pub fn pack_cached(
    cache: &Cache,
    req: &PackRequest,
    progress: impl FnMut(&Progress),
) -> Result<(Packing, bool), CachedError> {
    match lookup(cache, req)? {
        Cached::Packing(p) => Ok((*p, true)),
        Cached::Failure(e) => Err(CachedError::Recorded(e)),
        Cached::Miss => Ok((pack_and_store(cache, req, progress)?, false)),
    }
}
