//! Orientational order of a packing: the order parameters of `geometry::order` (S2 eq. 6, C4
//! eq. 7, local versions eqs. 11, 12), with the neighbours taken from the packing's contacts.

pub use crate::geometry::order::*;

/// [`Order`] of a packing, neighbours from its contacts (η < 1, rattlers included).
pub fn packing_order(packing: &crate::io::Packing) -> Result<Order, super::AnalysisError> {
    Ok(packing_order_and_neighbors(packing)?.0)
}

/// [`Order`] of a packing and each particle's contacting neighbours (their count is the
/// particle's contact number).
pub fn packing_order_and_neighbors(
    packing: &crate::io::Packing,
) -> Result<(Order, Vec<Vec<usize>>), super::AnalysisError> {
    let mut sys = super::state::system_from_packing(packing)?;
    let contacts = sys.contacts()?;
    let nb = neighbors(
        sys.n(),
        contacts
            .iter()
            .map(|c| (c.pair.i as usize, c.pair.j as usize)),
    );
    Ok((order(&sys.shape, &sys.orientations, &nb), nb))
}
