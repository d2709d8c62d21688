//! Little-endian words for kestrel's binary result files: an accumulator's sums
//! ([`crate::stats::Accumulator::to_bytes`]) and the partial results of a shard built on them.
//! Every count read is bounded, and allocations follow the bytes actually present, so a damaged
//! file is refused with a message, never a panic or a huge allocation.

/// Appends `x` as a 64-bit little-endian word.
pub fn put_word(b: &mut Vec<u8>, x: usize) {
    b.extend_from_slice(&(x as u64).to_le_bytes());
}

/// Appends `s` as its length (a word) and its UTF-8 bytes.
pub fn put_text(b: &mut Vec<u8>, s: &str) {
    put_word(b, s.len());
    b.extend_from_slice(s.as_bytes());
}

/// A reader over bytes written with [`put_word`] and [`put_text`].
#[derive(Debug, Clone, Copy)]
pub struct Reader<'a> {
    /// The bytes not read yet.
    pub rest: &'a [u8],
}

impl<'a> Reader<'a> {
    /// A reader over `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Self { rest: bytes }
    }

    /// The next `n` bytes.
    ///
    /// # Errors
    ///
    /// "truncated" if fewer are left.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        if self.rest.len() < n {
            return Err("truncated".into());
        }
        let (head, rest) = self.rest.split_at(n);
        self.rest = rest;
        Ok(head)
    }

    /// A 32-bit little-endian word.
    ///
    /// # Errors
    ///
    /// As [`Reader::take`].
    pub fn u32(&mut self) -> Result<u32, String> {
        let mut w = [0u8; 4];
        w.copy_from_slice(self.take(4)?);
        Ok(u32::from_le_bytes(w))
    }

    /// A count or an index (a 64-bit word), at most 2^48.
    ///
    /// # Errors
    ///
    /// As [`Reader::take`]; "a count out of range" above 2^48.
    pub fn word(&mut self) -> Result<usize, String> {
        let mut w = [0u8; 8];
        w.copy_from_slice(self.take(8)?);
        usize::try_from(u64::from_le_bytes(w))
            .ok()
            .filter(|&x| x <= 1 << 48)
            .ok_or_else(|| "a count out of range".to_string())
    }

    /// A text written by [`put_text`].
    ///
    /// # Errors
    ///
    /// As [`Reader::word`]; "not UTF-8".
    pub fn text(&mut self) -> Result<String, String> {
        let n = self.word()?;
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "text that is not UTF-8".to_string())
    }
}
