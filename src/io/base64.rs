//! Standard base64 (RFC 4648 alphabet, `=` padding) as VTK XML uses it for inline binary data.
//!
//! The decoder skips whitespace and accepts a stream made of several separately padded pieces
//! (some VTK writers encode the byte-count header and the data separately, so `=` may appear
//! in the middle); the decoded pieces are concatenated.

const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

/// Appends the base64 encoding of `data` to `out`.
pub(crate) fn encode_into(data: &[u8], out: &mut String) {
    out.reserve(data.len().div_ceil(3) * 4);
    for chunk in data.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = ((b[0] as u32) << 16) | ((b[1] as u32) << 8) | b[2] as u32;
        let chars = [(n >> 18) & 63, (n >> 12) & 63, (n >> 6) & 63, n & 63];
        for (i, &c) in chars.iter().enumerate() {
            out.push(if i <= chunk.len() { ALPHABET[c as usize] as char } else { '=' });
        }
    }
}

/// The base64 encoding of `data`.
#[cfg(test)]
pub(crate) fn encode(data: &[u8]) -> String {
    let mut s = String::new();
    encode_into(data, &mut s);
    s
}

/// Sextet value of each byte; `INVALID` for bytes outside the alphabet.
const INVALID: u8 = 0xFF;
const TABLE: [u8; 256] = {
    let mut t = [INVALID; 256];
    let mut i = 0;
    while i < 64 {
        t[ALPHABET[i] as usize] = i as u8;
        i += 1;
    }
    t
};

fn value(c: u8) -> Option<u32> {
    let v = TABLE[c as usize];
    if v == INVALID { None } else { Some(v as u32) }
}

/// Decodes base64 text, ignoring whitespace. Errors describe the first offending character.
pub(crate) fn decode(text: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    let mut acc = 0u32;
    let mut n = 0usize; // sextets in the current quantum
    let mut pad = 0usize; // '=' seen in the current quantum
    let mut i = 0usize;
    while i < text.len() {
        // fast path: four alphabet characters at a quantum boundary
        if n == 0 && i + 4 <= text.len() {
            let q = [TABLE[text[i] as usize], TABLE[text[i + 1] as usize], TABLE[text[i + 2] as usize], TABLE[text[i + 3] as usize]];
            if q.iter().all(|&v| v != INVALID) {
                let w = ((q[0] as u32) << 18) | ((q[1] as u32) << 12) | ((q[2] as u32) << 6) | q[3] as u32;
                out.extend_from_slice(&[(w >> 16) as u8, (w >> 8) as u8, w as u8]);
                i += 4;
                continue;
            }
        }
        let c = text[i];
        i += 1;
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            if n < 2 {
                return Err(format!("misplaced padding `=` at character {}", i - 1));
            }
            pad += 1;
            if n + pad == 4 {
                // close the quantum: 2 sextets → 1 byte, 3 → 2 bytes
                let bits = acc << (6 * (4 - n));
                out.push((bits >> 16) as u8);
                if n == 3 {
                    out.push((bits >> 8) as u8);
                }
                acc = 0;
                n = 0;
                pad = 0;
            }
            continue;
        }
        if pad > 0 {
            return Err(format!("data after incomplete padding at character {}", i - 1));
        }
        let v = value(c).ok_or_else(|| format!("invalid base64 character {:?} at character {}", c as char, i - 1))?;
        acc = (acc << 6) | v;
        n += 1;
        if n == 4 {
            out.extend_from_slice(&[(acc >> 16) as u8, (acc >> 8) as u8, acc as u8]);
            acc = 0;
            n = 0;
        }
    }
    match (n, pad) {
        (0, 0) => Ok(out),
        // unpadded tail (tolerated: some encoders omit the padding)
        (2, 0) => {
            out.push((acc >> 4) as u8);
            Ok(out)
        }
        (3, 0) => {
            out.extend_from_slice(&[(acc >> 10) as u8, (acc >> 2) as u8]);
            Ok(out)
        }
        _ => Err("truncated base64 data (incomplete final group)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 4648 §10 test vectors.
    #[test]
    fn rfc4648_vectors() {
        let cases = [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")];
        for (plain, coded) in cases {
            assert_eq!(encode(plain.as_bytes()), coded);
            assert_eq!(decode(coded.as_bytes()).unwrap(), plain.as_bytes());
        }
    }

    #[test]
    fn separately_padded_pieces_concatenate() {
        let joined = format!("{}\n {}", encode(b"ab"), encode(b"cdef"));
        assert_eq!(decode(joined.as_bytes()).unwrap(), b"abcdef");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(decode(b"Zm9v!").is_err());
        assert!(decode(b"Z").is_err());
        assert!(decode(b"=Zm9").is_err());
        assert!(decode(b"Zg=x").is_err());
    }

    #[test]
    fn all_byte_values_round_trip() {
        let data: Vec<u8> = (0..=255u8).chain((0..=255u8).rev()).collect();
        for len in 0..data.len() {
            assert_eq!(decode(encode(&data[..len]).as_bytes()).unwrap(), &data[..len]);
        }
    }
}
