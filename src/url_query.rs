//! URL query strings (`a=1&b=x%20y`): splitting into pieces and key/value pairs, and
//! percent-decoding. Pure; shared by the app's URL parameters and the server's `?token=`.
//!
//! The rules, as browsers write queries: pieces are separated by `&` and empty pieces are
//! skipped; a piece splits at its first `=`; `+` decodes to a space; `%XY` with two hex
//! digits decodes to that byte, and a `%` not followed by two hex digits stays as it is;
//! the decoded bytes are read as UTF-8, invalid sequences becoming U+FFFD.

/// Decode `+` and `%XY` escapes (see the module doc). Never fails: a malformed escape is
/// kept as text.
pub fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'+' => out.push(b' '),
            b'%' => match text
                .get(i + 1..i + 3)
                .and_then(|hex| u8::from_str_radix(hex, 16).ok())
            {
                Some(byte) => {
                    out.push(byte);
                    i += 2;
                }
                None => out.push(b'%'),
            },
            other => out.push(other),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The `&`-separated pieces of a query without its `?` (as an HTTP request URI's query
/// is given), undecoded; empty pieces are skipped.
pub fn raw_pieces(query: &str) -> impl Iterator<Item = &str> {
    query.split('&').filter(|piece| !piece.is_empty())
}

/// The pieces of a query as a page's `location.search` gives it: one leading `?` is
/// skipped, then as [`raw_pieces`].
pub fn pieces(search: &str) -> impl Iterator<Item = &str> {
    raw_pieces(search.strip_prefix('?').unwrap_or(search))
}

/// A piece split at its first `=`, undecoded: `(key, Some(value))`, or `(piece, None)`
/// when it has no `=`.
pub fn key_value(piece: &str) -> (&str, Option<&str>) {
    match piece.split_once('=') {
        Some((key, value)) => (key, Some(value)),
        None => (piece, None),
    }
}

/// The decoded `(key, value)` pairs of a query (leading `?` skipped, as [`pieces`]); a
/// piece without `=` gives an empty value.
pub fn pairs(search: &str) -> impl Iterator<Item = (String, String)> + '_ {
    pieces(search).map(|piece| {
        let (key, value) = key_value(piece);
        (percent_decode(key), percent_decode(value.unwrap_or("")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_escapes_and_plus() {
        assert_eq!(percent_decode("s%20e%2Bcret"), "s e+cret");
        assert_eq!(percent_decode("a+b"), "a b");
        assert_eq!(percent_decode("ws%3A%2F%2Fh%3a9090"), "ws://h:9090");
        assert_eq!(percent_decode("%C3%A9"), "é");
        assert_eq!(percent_decode("plain"), "plain");
        assert_eq!(percent_decode(""), "");
    }

    #[test]
    fn malformed_escapes_stay_as_text() {
        assert_eq!(percent_decode("%zz%4"), "%zz%4");
        assert_eq!(percent_decode("%"), "%");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%4"), "%4");
        assert_eq!(percent_decode("%%41"), "%A");
        assert_eq!(percent_decode("%g1x"), "%g1x");
        // Only the two characters after `%` are tried; a multi-byte character there is not
        // an escape and is kept whole.
        assert_eq!(percent_decode("%é1"), "%é1");
        assert_eq!(percent_decode("%4é"), "%4é");
        // Bytes that are not UTF-8 become U+FFFD.
        assert_eq!(percent_decode("%FF"), "\u{FFFD}");
        // `u8::from_str_radix` takes a leading `+` as a sign: `%+A` is byte 0x0A. Both
        // former copies behaved so; kept.
        assert_eq!(percent_decode("%+A"), "\n");
    }

    #[test]
    fn splits_pieces_and_pairs() {
        let got: Vec<_> = pieces("?a=1&&b&c=x=y&").collect();
        assert_eq!(got, ["a=1", "b", "c=x=y"]);
        assert_eq!(pieces("a").collect::<Vec<_>>(), ["a"]);
        assert_eq!(pieces("").count(), 0);
        assert_eq!(pieces("?").count(), 0);
        // Only one `?` is a prefix; `raw_pieces` keeps it.
        assert_eq!(pieces("??a").collect::<Vec<_>>(), ["?a"]);
        assert_eq!(raw_pieces("?a=1").collect::<Vec<_>>(), ["?a=1"]);
        assert_eq!(key_value("c=x=y"), ("c", Some("x=y")));
        assert_eq!(key_value("b"), ("b", None));
        assert_eq!(key_value("=v"), ("", Some("v")));
        let got: Vec<_> = pairs("?k%31=v+1&flag&ws=ws%3A%2F%2Fh").collect();
        assert_eq!(
            got,
            [
                ("k1".to_string(), "v 1".to_string()),
                ("flag".to_string(), String::new()),
                ("ws".to_string(), "ws://h".to_string()),
            ]
        );
    }
}
