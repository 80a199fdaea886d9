//! CiA 301 PDO objects: the communication parameters (0x1400 RPDO1, 0x1800 TPDO1) and the
//! mapping (0x1600, 0x1A00), as the master writes them at start-up and a drive's object
//! dictionary holds them.
//!
//! A mapping entry is `index << 16 | sub << 8 | bits`. A PDO's mapping may only change while
//! the PDO is invalid (bit 31 of its COB-ID set) and its sub-index 0 is 0; the master destroys
//! the PDO, clears the count, writes the entries, sets the count, and creates the PDO again
//! (CiA 301, "PDO mapping procedure").

/// RPDO1 communication parameter: :1 COB-ID (u32), :2 transmission type (u8).
pub const OD_RPDO1_COMM: u16 = 0x1400;
/// RPDO1 mapping: :0 number of entries (u8), :1..=8 entries (u32).
pub const OD_RPDO1_MAPPING: u16 = 0x1600;
/// TPDO1 communication parameter: :1 COB-ID (u32), :2 transmission type (u8), :3 inhibit time
/// (u16, 100 µs), :5 event timer (u16, ms).
pub const OD_TPDO1_COMM: u16 = 0x1800;
/// TPDO1 mapping: :0 number of entries (u8), :1..=8 entries (u32).
pub const OD_TPDO1_MAPPING: u16 = 0x1A00;
/// Communication cycle period (0x1006, u32, µs): the SYNC interval a device may supervise.
pub const OD_COMM_CYCLE_PERIOD: u16 = 0x1006;

/// Sub-index of a PDO's COB-ID.
pub const SUB_COB_ID: u8 = 1;
/// Sub-index of a PDO's transmission type.
pub const SUB_TRANSMISSION_TYPE: u8 = 2;
/// Sub-index of a TPDO's inhibit time (100 µs units).
pub const SUB_INHIBIT_TIME: u8 = 3;
/// Sub-index of a TPDO's event timer (ms).
pub const SUB_EVENT_TIMER: u8 = 5;

/// Bit 31 of a PDO COB-ID: the PDO does not exist (invalid).
pub const COB_ID_INVALID: u32 = 1 << 31;
/// Bit 30 of a TPDO COB-ID: no RTR allowed (devices set it their own way; not compared).
pub const COB_ID_NO_RTR: u32 = 1 << 30;
/// Transmission type 1: synchronous, every SYNC (an RPDO acts at the next SYNC, a TPDO goes
/// out after each).
pub const TRANSMISSION_SYNC_EVERY: u8 = 1;
/// Transmission type 0xFF: event-driven, device profile specific (an RPDO acts on arrival).
pub const TRANSMISSION_EVENT_PROFILE: u8 = 0xFF;
/// Transmission type 0xFE: event-driven, manufacturer specific.
pub const TRANSMISSION_EVENT_VENDOR: u8 = 0xFE;
/// The largest synchronous cyclic transmission type (every 240th SYNC).
pub const TRANSMISSION_SYNC_MAX: u8 = 240;

/// Most entries a PDO mapping holds.
pub const MAX_ENTRIES: usize = 8;

/// One mapped object: where it is and how many bits of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MappedObject {
    /// Index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    /// Length in bits (8, 16 or 32 here).
    pub bits: u8,
}

impl MappedObject {
    /// `index:sub`, `bits` long.
    #[must_use]
    pub const fn new(index: u16, sub: u8, bits: u8) -> Self {
        Self { index, sub, bits }
    }

    /// The mapping entry (`index << 16 | sub << 8 | bits`).
    #[must_use]
    pub const fn entry(self) -> u32 {
        ((self.index as u32) << 16) | ((self.sub as u32) << 8) | self.bits as u32
    }

    /// The object of a mapping entry.
    #[must_use]
    pub const fn from_entry(entry: u32) -> Self {
        Self { index: (entry >> 16) as u16, sub: (entry >> 8) as u8, bits: entry as u8 }
    }

    /// Length in whole bytes (0 for a length that is not a multiple of 8).
    #[must_use]
    pub const fn bytes(self) -> usize {
        if self.bits.is_multiple_of(8) { (self.bits / 8) as usize } else { 0 }
    }
}

/// A PDO mapping: up to [`MAX_ENTRIES`] objects in order. Fixed-size, `Copy`. Two mappings
/// are equal when they map the same objects in the same order (entries past the count, which
/// are not in force, do not count).
#[derive(Debug, Clone, Copy, Default)]
pub struct PdoMapping {
    entries: [u32; MAX_ENTRIES],
    count: u8,
}

impl PartialEq for PdoMapping {
    fn eq(&self, other: &Self) -> bool {
        self.count == other.count && self.objects().eq(other.objects())
    }
}

impl Eq for PdoMapping {}

impl PdoMapping {
    /// The mapping of `objects` (the first [`MAX_ENTRIES`]).
    #[must_use]
    pub fn of(objects: &[MappedObject]) -> Self {
        let mut m = Self::default();
        for (slot, o) in m.entries.iter_mut().zip(objects) {
            *slot = o.entry();
        }
        m.count = u8::try_from(objects.len().min(MAX_ENTRIES)).unwrap_or(0);
        m
    }

    /// Sub-index 0: the number of entries in force.
    #[must_use]
    pub const fn count(&self) -> u8 {
        self.count
    }

    /// Entry `sub` (1..=8), in force or not; `None` outside 1..=8.
    #[must_use]
    pub fn entry(&self, sub: u8) -> Option<u32> {
        usize::from(sub).checked_sub(1).and_then(|i| self.entries.get(i).copied())
    }

    /// Sets entry `sub` (1..=8); false outside that range.
    pub fn set_entry(&mut self, sub: u8, entry: u32) -> bool {
        match usize::from(sub).checked_sub(1).and_then(|i| self.entries.get_mut(i)) {
            Some(slot) => {
                *slot = entry;
                true
            }
            None => false,
        }
    }

    /// Sets sub-index 0 (clamped to [`MAX_ENTRIES`]).
    pub fn set_count(&mut self, count: u8) {
        self.count = count.min(MAX_ENTRIES as u8);
    }

    /// The objects in force, in order.
    pub fn objects(&self) -> impl Iterator<Item = MappedObject> + '_ {
        self.entries.iter().take(usize::from(self.count)).map(|&e| MappedObject::from_entry(e))
    }

    /// Length of the PDO in bytes.
    #[must_use]
    pub fn len_bytes(&self) -> usize {
        self.objects().map(MappedObject::bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_round_trip_and_the_length_adds_up() {
        let sw = MappedObject::new(0x6041, 0, 16);
        assert_eq!(sw.entry(), 0x6041_0010);
        assert_eq!(MappedObject::from_entry(0x607A_0020), MappedObject::new(0x607A, 0, 32));
        let mut m = PdoMapping::of(&[sw, MappedObject::new(0x6064, 0, 32)]);
        assert_eq!((m.count(), m.len_bytes()), (2, 6));
        assert_eq!(m.entry(1), Some(0x6041_0010));
        assert_eq!(m.entry(0), None);
        assert_eq!(m.entry(9), None);
        assert!(!m.set_entry(9, 0));
        m.set_count(0);
        assert_eq!(m.len_bytes(), 0);
        m.set_count(200);
        assert_eq!(m.count(), 8);
    }
}
