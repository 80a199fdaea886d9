//! Fixed-size text fields: UTF-8, NUL-padded, no heap.

/// Writes `text` into `buf`, NUL-padded. Text longer than the buffer is cut at the last
/// character boundary that fits, so the stored bytes are always valid UTF-8. Interior NULs end
/// the text (a NUL cannot be stored). Returns the number of bytes stored.
pub fn write_text<const N: usize>(buf: &mut [u8; N], text: &str) -> usize {
    let text = match text.find('\0') {
        Some(i) => text.get(..i).unwrap_or(""),
        None => text,
    };
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let bytes = text.as_bytes().get(..end).unwrap_or(&[]);
    *buf = [0; N];
    for (d, s) in buf.iter_mut().zip(bytes) {
        *d = *s;
    }
    end
}

/// The text in `buf`: the bytes before the first NUL, if they are UTF-8 and every byte after
/// the first NUL is NUL. On failure, the offset of the first bad byte.
pub fn read_text(buf: &[u8]) -> Result<&str, usize> {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let (text, pad) = buf.split_at(end);
    let text = core::str::from_utf8(text).map_err(|e| e.valid_up_to())?;
    if let Some(i) = pad.iter().position(|&b| b != 0) {
        return Err(end + i);
    }
    Ok(text)
}

/// The longest valid prefix of the text in `buf` (up to the first NUL or the first byte that
/// is not UTF-8): for displaying a field that failed [`read_text`].
#[must_use]
pub fn read_text_lossy(buf: &[u8]) -> &str {
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    let text = buf.get(..end).unwrap_or(&[]);
    match core::str::from_utf8(text) {
        Ok(s) => s,
        Err(e) => core::str::from_utf8(text.get(..e.valid_up_to()).unwrap_or(&[])).unwrap_or(""),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_padding() {
        let mut buf = [0xffu8; 8];
        assert_eq!(write_text(&mut buf, "abc"), 3);
        assert_eq!(&buf, b"abc\0\0\0\0\0");
        assert_eq!(read_text(&buf), Ok("abc"));
        assert_eq!(write_text(&mut buf, ""), 0);
        assert_eq!(read_text(&buf), Ok(""));
    }

    #[test]
    fn cut_at_char_boundary() {
        let mut buf = [0u8; 5];
        // "é" is two bytes: "abcé" is 5 bytes and fits, "abcdé" is 6 and is cut to "abcd".
        assert_eq!(write_text(&mut buf, "abcé"), 5);
        assert_eq!(read_text(&buf), Ok("abcé"));
        assert_eq!(write_text(&mut buf, "abcdé"), 4);
        assert_eq!(read_text(&buf), Ok("abcd"));
        let mut full = [0u8; 3];
        assert_eq!(write_text(&mut full, "xyz"), 3);
        assert_eq!(read_text(&full), Ok("xyz"));
    }

    #[test]
    fn interior_nul_ends_text() {
        let mut buf = [0u8; 8];
        assert_eq!(write_text(&mut buf, "ab\0cd"), 2);
        assert_eq!(read_text(&buf), Ok("ab"));
    }

    #[test]
    fn bad_text_is_refused() {
        assert_eq!(read_text(&[b'a', 0xff, 0]), Err(1));
        assert_eq!(read_text(&[b'a', 0, b'b']), Err(2));
        assert_eq!(read_text_lossy(&[b'a', 0xff, 0]), "a");
        assert_eq!(read_text_lossy(&[b'a', 0, b'b']), "a");
    }
}
