//! A minimal XML reader for VTK XML files: elements, attributes (with the predefined and numeric
//! entities), comments, processing instructions and CDATA; element content is kept as a byte
//! range into the input so large inline arrays are not copied. No DTDs or namespaces (VTK
//! files use neither). Nesting is limited to [`MAX_DEPTH`] so hostile input cannot overflow
//! the stack. At the end of the input, open elements are closed (the caller cuts the file
//! before VTK's raw `AppendedData` section, which is not XML).

/// Deeper nesting than this is refused (VTK files nest 5 levels).
pub(crate) const MAX_DEPTH: usize = 32;

#[derive(Debug)]
pub(crate) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub children: Vec<Element>,
    /// Byte range of the element's leading text: from its start tag to its end tag or to its
    /// first child or comment, whichever comes first (VTK puts array data first and may follow
    /// it with `<InformationKey>` children).
    pub content: (usize, usize),
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }
    pub fn children_named<'s>(&'s self, name: &'s str) -> impl Iterator<Item = &'s Element> + 's {
        self.children.iter().filter(move |c| c.name == name)
    }
}

struct Parser<'a> {
    d: &'a [u8],
    pos: usize,
}

fn is_name_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || matches!(b, b'_' | b':' | b'.' | b'-') || b >= 0x80
}

impl<'a> Parser<'a> {
    fn starts(&self, s: &[u8]) -> bool {
        self.d[self.pos..].starts_with(s)
    }
    fn skip_ws(&mut self) {
        while self.pos < self.d.len() && self.d[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }
    fn skip_past(&mut self, end: &[u8], what: &str) -> Result<(), String> {
        match find(&self.d[self.pos..], end) {
            Some(i) => {
                self.pos += i + end.len();
                Ok(())
            }
            None => Err(format!("unterminated {what}")),
        }
    }
    /// Skips comments, processing instructions and declarations; true if something was skipped.
    fn skip_misc(&mut self) -> Result<bool, String> {
        if self.starts(b"<!--") {
            self.skip_past(b"-->", "comment")?;
        } else if self.starts(b"<?") {
            self.skip_past(b"?>", "processing instruction")?;
        } else if self.starts(b"<![CDATA[") {
            self.skip_past(b"]]>", "CDATA section")?;
        } else if self.starts(b"<!") {
            self.skip_past(b">", "declaration")?;
        } else {
            return Ok(false);
        }
        Ok(true)
    }
    fn name(&mut self) -> Result<String, String> {
        let start = self.pos;
        while self.pos < self.d.len() && is_name_byte(self.d[self.pos]) {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(format!("expected a name at byte {start}"));
        }
        Ok(String::from_utf8_lossy(&self.d[start..self.pos]).into_owned())
    }

    /// Parses `<name attr="v" …` up to and including `>` or `/>`; returns (name, attrs, empty).
    fn start_tag(&mut self) -> Result<(String, Vec<(String, String)>, bool), String> {
        if !self.starts(b"<") {
            return Err(format!("expected `<` at byte {}", self.pos));
        }
        self.pos += 1;
        let name = self.name()?;
        let mut attrs = Vec::new();
        loop {
            self.skip_ws();
            if self.starts(b"/>") {
                self.pos += 2;
                return Ok((name, attrs, true));
            }
            if self.starts(b">") {
                self.pos += 1;
                return Ok((name, attrs, false));
            }
            if self.pos >= self.d.len() {
                return Err(format!("unterminated start tag <{name}>"));
            }
            let key = self.name()?;
            self.skip_ws();
            if !self.starts(b"=") {
                return Err(format!("attribute `{key}` of <{name}> has no value"));
            }
            self.pos += 1;
            self.skip_ws();
            let quote = *self.d.get(self.pos).ok_or("unterminated attribute")?;
            if quote != b'"' && quote != b'\'' {
                return Err(format!("attribute `{key}` of <{name}> is not quoted"));
            }
            self.pos += 1;
            let len = self.d[self.pos..].iter().position(|&b| b == quote).ok_or_else(|| format!("unterminated value of attribute `{key}`"))?;
            let raw = String::from_utf8_lossy(&self.d[self.pos..self.pos + len]).into_owned();
            self.pos += len + 1;
            attrs.push((key, unescape(&raw)));
        }
    }

    fn element(&mut self, depth: usize) -> Result<Element, String> {
        if depth > MAX_DEPTH {
            return Err(format!("elements nested deeper than {MAX_DEPTH} levels"));
        }
        let (name, attrs, empty) = self.start_tag()?;
        let start = self.pos;
        let mut el = Element { name, attrs, children: Vec::new(), content: (start, start) };
        if empty {
            return Ok(el);
        }
        let mut text_end: Option<usize> = None;
        loop {
            match self.d[self.pos..].iter().position(|&b| b == b'<') {
                None => {
                    // end of input: close (see the module documentation)
                    self.pos = self.d.len();
                    el.content = (start, text_end.unwrap_or(self.pos));
                    return Ok(el);
                }
                Some(i) => self.pos += i,
            }
            if self.starts(b"</") {
                let end = self.pos;
                self.pos += 2;
                let close = self.name()?;
                if close != el.name {
                    return Err(format!("</{close}> closes <{}>", el.name));
                }
                self.skip_ws();
                if !self.starts(b">") {
                    return Err(format!("malformed end tag </{close}>"));
                }
                self.pos += 1;
                el.content = (start, text_end.unwrap_or(end));
                return Ok(el);
            }
            text_end.get_or_insert(self.pos);
            if !self.skip_misc()? {
                el.children.push(self.element(depth + 1)?);
            }
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// The position of `needle` in `hay`.
pub(crate) fn find_bytes(hay: &[u8], needle: &[u8]) -> Option<usize> {
    find(hay, needle)
}

/// Replaces `&amp;`, `&lt;`, `&gt;`, `&quot;`, `&apos;` and `&#N;`/`&#xN;`.
pub(crate) fn unescape(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        rest = &rest[i..];
        let Some(j) = rest.find(';') else { break };
        let ent = &rest[1..j];
        let c = match ent {
            "amp" => Some('&'),
            "lt" => Some('<'),
            "gt" => Some('>'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ if ent.starts_with("#x") || ent.starts_with("#X") => u32::from_str_radix(&ent[2..], 16).ok().and_then(char::from_u32),
            _ if ent.starts_with('#') => ent[1..].parse().ok().and_then(char::from_u32),
            _ => None,
        };
        match c {
            Some(c) => {
                out.push(c);
                rest = &rest[j + 1..];
            }
            None => {
                out.push('&');
                rest = &rest[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// Escapes text for an attribute value.
pub(crate) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 => out.push_str(&format!("&#{};", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// Parses the root element of an XML document.
pub(crate) fn parse_document(d: &[u8]) -> Result<(Element, usize), String> {
    let mut p = Parser { d, pos: 0 };
    if p.starts(b"\xEF\xBB\xBF") {
        p.pos = 3;
    }
    loop {
        p.skip_ws();
        if !p.skip_misc()? {
            break;
        }
    }
    let root = p.element(0)?;
    Ok((root, p.pos))
}

/// Parses a single start tag at the start of `d` (used for `<AppendedData …>`): its attributes
/// and the position just after it.
pub(crate) fn parse_start_tag(d: &[u8]) -> Result<(Vec<(String, String)>, usize), String> {
    let mut p = Parser { d, pos: 0 };
    let (_, attrs, _) = p.start_tag()?;
    Ok((attrs, p.pos))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_nested_elements_attributes_and_content() {
        let doc = br#"<?xml version="1.0"?><!-- c --><A x="1 &amp; 2"><B/><C y='&lt;&#65;'>text<Info k="1">9</Info></C></A>"#;
        let (root, _) = parse_document(doc).unwrap();
        assert_eq!(root.name, "A");
        assert_eq!(root.attr("x"), Some("1 & 2"));
        assert_eq!(root.children.len(), 2);
        let c = root.child("C").unwrap();
        assert_eq!(c.attr("y"), Some("<A"));
        assert_eq!(&doc[c.content.0..c.content.1], b"text");
    }

    #[test]
    fn rejects_mismatched_tags_and_deep_nesting() {
        assert!(parse_document(b"<A><B></A>").is_err());
        let deep = "<a>".repeat(MAX_DEPTH + 5);
        assert!(parse_document(deep.as_bytes()).is_err());
    }

    #[test]
    fn escape_round_trips() {
        let s = "a<b>&\"c'\u{1}é";
        assert_eq!(unescape(&escape(s)), s);
    }
}
