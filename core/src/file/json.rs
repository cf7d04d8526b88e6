//! A minimal JSON pull lexer for the safetensors header: no allocation, no recursion (the
//! callers follow the format's fixed schema), strings handed out as their raw text.
//!
//! The metadata's own documents (`config`, `input_normalisation`) are read with
//! serde-json-core (`metadata`); the header around them stays with this lexer, because:
//! - its errors name the byte of the file ([`Error::HeaderSyntax`](crate::Error) `offset`,
//!   tested), and serde-json-core reports no position;
//! - the header is a map of up to 2048 tensor names, each kept as a span of the header (the
//!   table stores offsets, not strings), and checked for length, escapes and order as it is
//!   read, with errors deferred until the checksum is verified: a streaming walk, not one
//!   deserialized value.

/// Deepest nesting of objects and arrays accepted; the format needs 4.
pub const MAX_DEPTH: u8 = 8;

/// Malformed JSON at `offset`, a byte offset in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyntaxError {
    pub offset: usize,
}

pub type Result<T> = core::result::Result<T, SyntaxError>;

/// A cursor over `text`, which starts at byte `base` of the file.
pub struct Lexer<'a> {
    text: &'a str,
    pos: usize,
    base: usize,
    depth: u8,
}

impl<'a> Lexer<'a> {
    /// A lexer over plain JSON.
    pub fn new(text: &'a str, base: usize) -> Self {
        Self {
            text,
            pos: 0,
            base,
            depth: 0,
        }
    }

    /// The file offset of the cursor.
    pub fn offset(&self) -> usize {
        self.base.saturating_add(self.pos)
    }

    fn error<T>(&self) -> Result<T> {
        Err(SyntaxError {
            offset: self.offset(),
        })
    }

    fn at(&self, i: usize) -> Option<u8> {
        self.text.as_bytes().get(self.pos.checked_add(i)?).copied()
    }

    fn advance(&mut self, n: usize) {
        self.pos = self.pos.saturating_add(n).min(self.text.len());
    }

    fn skip_ws(&mut self) {
        while let Some(b' ' | b'\n' | b'\r' | b'\t') = self.at(0) {
            self.advance(1);
        }
    }

    /// The next token's first byte after whitespace.
    pub fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.at(0)
    }

    /// Consumes the structural byte `c`.
    fn eat(&mut self, c: u8) -> Result<()> {
        if self.peek() != Some(c) {
            return self.error();
        }
        self.advance(1);
        Ok(())
    }

    fn open(&mut self, c: u8) -> Result<()> {
        self.eat(c)?;
        if self.depth >= MAX_DEPTH {
            return self.error();
        }
        self.depth += 1;
        Ok(())
    }

    /// Whether another member follows (consuming the `,`), or the container ends at `close`.
    fn more(&mut self, close: u8, first: &mut bool) -> Result<bool> {
        if self.peek() == Some(close) {
            self.advance(1);
            self.depth = self.depth.saturating_sub(1);
            return Ok(false);
        }
        if !*first {
            self.eat(b',')?;
        }
        *first = false;
        Ok(true)
    }

    pub fn begin_object(&mut self) -> Result<()> {
        self.open(b'{')
    }

    /// The next key (raw text, file offset) of the current object, or `None` at its end.
    /// `first` starts `true` for each object.
    pub fn next_key(&mut self, first: &mut bool) -> Result<Option<(&'a str, usize)>> {
        if !self.more(b'}', first)? {
            return Ok(None);
        }
        let key = self.string()?;
        self.eat(b':')?;
        Ok(Some(key))
    }

    pub fn begin_array(&mut self) -> Result<()> {
        self.open(b'[')
    }

    /// Whether another element of the current array follows. `first` starts `true`.
    pub fn next_item(&mut self, first: &mut bool) -> Result<bool> {
        self.more(b']', first)
    }

    /// A string: its raw text between the quotes (escapes validated, not decoded) and the
    /// file offset of that text.
    pub fn string(&mut self) -> Result<(&'a str, usize)> {
        self.eat(b'"')?;
        let start = self.pos;
        loop {
            match self.at(0) {
                Some(b'"') => break,
                Some(b'\\') => self.escape()?,
                Some(0..=0x1f) | None => return self.error(),
                _ => self.advance(1),
            }
        }
        let Some(text) = self.text.get(start..self.pos) else {
            return self.error();
        };
        self.advance(1);
        Ok((text, self.base.saturating_add(start)))
    }

    fn escape(&mut self) -> Result<()> {
        match self.at(1) {
            Some(b'"' | b'\\' | b'/' | b'b' | b'f' | b'n' | b'r' | b't') => self.advance(2),
            Some(b'u') => {
                for i in 2..6 {
                    if !self.at(i).is_some_and(|h| h.is_ascii_hexdigit()) {
                        self.advance(i);
                        return self.error();
                    }
                }
                self.advance(6);
            }
            _ => {
                self.advance(1);
                return self.error();
            }
        }
        Ok(())
    }

    fn digits(&mut self) -> Result<()> {
        if !self.at(0).is_some_and(|b| b.is_ascii_digit()) {
            return self.error();
        }
        while self.at(0).is_some_and(|b| b.is_ascii_digit()) {
            self.advance(1);
        }
        Ok(())
    }

    /// A number, as its text (JSON's grammar, so `FromStr` of f32/usize reads it as JSON means).
    pub fn number(&mut self) -> Result<&'a str> {
        self.skip_ws();
        let start = self.pos;
        if self.at(0) == Some(b'-') {
            self.advance(1);
        }
        if self.at(0) == Some(b'0') {
            self.advance(1);
        } else {
            self.digits()?;
        }
        if self.at(0) == Some(b'.') {
            self.advance(1);
            self.digits()?;
        }
        if matches!(self.at(0), Some(b'e' | b'E')) {
            self.advance(1);
            if matches!(self.at(0), Some(b'+' | b'-')) {
                self.advance(1);
            }
            self.digits()?;
        }
        match self.text.get(start..self.pos) {
            Some(t) => Ok(t),
            None => self.error(),
        }
    }

    /// A non-negative integer that fits u64.
    pub fn integer(&mut self) -> Result<u64> {
        self.skip_ws();
        let at = self.offset();
        let text = self.number()?;
        match text.bytes().all(|b| b.is_ascii_digit()) {
            true => text.parse().map_err(|_| SyntaxError { offset: at }),
            false => Err(SyntaxError { offset: at }),
        }
    }

    /// Checks that only whitespace remains.
    pub fn finish(&mut self) -> Result<()> {
        self.skip_ws();
        if self.pos == self.text.len() {
            Ok(())
        } else {
            self.error()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_objects_arrays_and_scalars() {
        let text = r#" {"a": [1, 20], "b\n": "x\"y", "c": -1.5e3} "#;
        let mut lx = Lexer::new(text, 100);
        lx.begin_object().unwrap();
        let mut first = true;
        assert_eq!(lx.next_key(&mut first).unwrap(), Some(("a", 103)));
        lx.begin_array().unwrap();
        let mut f = true;
        assert!(lx.next_item(&mut f).unwrap());
        assert_eq!(lx.integer().unwrap(), 1);
        assert!(lx.next_item(&mut f).unwrap());
        assert_eq!(lx.integer().unwrap(), 20);
        assert!(!lx.next_item(&mut f).unwrap());
        assert_eq!(lx.next_key(&mut first).unwrap().unwrap().0, "b\\n");
        assert_eq!(lx.string().unwrap().0, "x\\\"y");
        assert_eq!(lx.next_key(&mut first).unwrap().unwrap().0, "c");
        assert_eq!(lx.number().unwrap(), "-1.5e3");
        assert_eq!(lx.next_key(&mut first).unwrap(), None);
        lx.finish().unwrap();
    }

    #[test]
    fn rejects_malformed_json_with_its_offset() {
        let bad = |text: &str| {
            let mut lx = Lexer::new(text, 8);
            let mut first = true;
            lx.begin_object()?;
            while lx.next_key(&mut first)?.is_some() {
                lx.integer()?;
            }
            lx.finish()
        };
        assert_eq!(bad(r#"{"a":1,}"#), Err(SyntaxError { offset: 15 }));
        assert_eq!(bad(r#"{"a":01}"#), Err(SyntaxError { offset: 14 }));
        assert_eq!(bad(r#"{"a":1} x"#), Err(SyntaxError { offset: 16 }));
        assert_eq!(bad(r#"{"a\q":1}"#), Err(SyntaxError { offset: 12 }));
        assert_eq!(bad("{\"a\x01\":1}"), Err(SyntaxError { offset: 11 }));
        assert_eq!(bad(r#"{"a":1"#), Err(SyntaxError { offset: 14 }));
        assert!(bad(r#"{"a":1.5}"#).is_err());
        assert!(bad(r#"{"a":99999999999999999999}"#).is_err());
        assert!(bad("").is_err());
    }

    #[test]
    fn bounds_nesting_depth() {
        let mut lx = Lexer::new("[[[[[[[[[]]]]]]]]]", 0);
        let results: [Result<()>; 9] = core::array::from_fn(|_| lx.begin_array());
        assert!(results[..8].iter().all(|r| r.is_ok()));
        assert_eq!(results[8], Err(SyntaxError { offset: 9 }));
    }
}
