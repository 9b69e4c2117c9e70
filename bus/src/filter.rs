//! Receive filters by identifier, with SocketCAN's id/mask semantics.

use sea_protocol::frame::{CanId, EXTENDED_ID_MAX, STANDARD_ID_MAX};

/// Accepts a frame when its identifier has the filter's format (11- or 29-bit) and
/// `frame_id & mask == id & mask` (SocketCAN's `can_filter`, with the format bit always
/// compared). A CANopen function-code filter, e.g. every TPDO1, is
/// `IdFilter::new(CanId::standard(0x180)?, 0x780)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct IdFilter {
    id: u32,
    mask: u32,
    extended: bool,
}

/// The filter list of a fresh endpoint: every standard and every extended identifier.
pub const ACCEPT_ALL: &[IdFilter] = &[IdFilter::any_standard(), IdFilter::any_extended()];

impl IdFilter {
    /// Frames of `id`'s format whose identifier equals `id` on the bits set in `mask`
    /// (bits beyond the identifier's width are ignored).
    pub const fn new(id: CanId, mask: u32) -> Self {
        let width = if id.is_extended() {
            EXTENDED_ID_MAX
        } else {
            STANDARD_ID_MAX
        };
        Self {
            id: id.raw() & mask & width,
            mask: mask & width,
            extended: id.is_extended(),
        }
    }

    /// Exactly the identifier `id`.
    pub const fn exact(id: CanId) -> Self {
        Self::new(id, u32::MAX)
    }

    /// Every 11-bit identifier.
    pub const fn any_standard() -> Self {
        Self {
            id: 0,
            mask: 0,
            extended: false,
        }
    }

    /// Every 29-bit identifier.
    pub const fn any_extended() -> Self {
        Self {
            id: 0,
            mask: 0,
            extended: true,
        }
    }

    /// Whether a frame with identifier `id` passes this filter.
    pub const fn accepts(&self, id: CanId) -> bool {
        id.is_extended() == self.extended && (id.raw() & self.mask) == self.id
    }

    /// The identifier bits compared (already masked).
    pub const fn id_bits(&self) -> u32 {
        self.id
    }

    /// The mask, limited to the identifier's width.
    pub const fn mask(&self) -> u32 {
        self.mask
    }

    /// Whether this filter matches 29-bit identifiers (else 11-bit ones).
    pub const fn is_extended(&self) -> bool {
        self.extended
    }
}

/// Whether any filter in `filters` accepts `id`.
pub(crate) fn any_accepts(filters: &[IdFilter], id: CanId) -> bool {
    filters.iter().any(|f| f.accepts(id))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn std_id(raw: u16) -> CanId {
        CanId::standard(raw).unwrap()
    }

    fn ext_id(raw: u32) -> CanId {
        CanId::extended(raw).unwrap()
    }

    #[test]
    fn function_code_filter_takes_every_node_of_one_cob() {
        let tpdo1 = IdFilter::new(std_id(0x180), 0x780);
        for node in 1..=127 {
            assert!(tpdo1.accepts(std_id(0x180 + node)), "node {node}");
        }
        assert!(!tpdo1.accepts(std_id(0x201)));
        assert!(!tpdo1.accepts(std_id(0x080)));
    }

    #[test]
    fn format_is_always_compared() {
        assert!(!IdFilter::exact(std_id(0x181)).accepts(ext_id(0x181)));
        assert!(!IdFilter::exact(ext_id(0x181)).accepts(std_id(0x181)));
        assert!(IdFilter::exact(ext_id(0x1234_5678)).accepts(ext_id(0x1234_5678)));
        assert!(!IdFilter::exact(ext_id(0x1234_5678)).accepts(ext_id(0x1234_5679)));
    }

    #[test]
    fn accept_all_takes_both_formats_and_empty_takes_none() {
        for id in [std_id(0), std_id(0x7FF), ext_id(0), ext_id(EXTENDED_ID_MAX)] {
            assert!(any_accepts(ACCEPT_ALL, id), "{id:?}");
            assert!(!any_accepts(&[], id), "{id:?}");
        }
    }

    #[test]
    fn mask_is_limited_to_identifier_width() {
        let f = IdFilter::new(std_id(0x7FF), u32::MAX);
        assert_eq!(f.mask(), STANDARD_ID_MAX);
        assert_eq!(f.id_bits(), 0x7FF);
    }
}
