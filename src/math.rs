//! A small LaTeX-subset renderer for the terminal.
//!
//! Lessons write maths as `$...$` (inline) and `$$...$$` (display). This module turns that LaTeX
//! into text a terminal can show, in two steps:
//!
//! 1. [`parse`] reads the source into a tree of [`Node`]s. It accepts exactly the subset listed in
//!    the lesson writers' brief; anything else (an unknown command, a stray `}`) is a
//!    [`MathError`] naming the problem and its position, so the lesson test can point at it.
//! 2. A layout pass turns the tree into a [`Grid`]: a rectangle of character cells with a
//!    *baseline* row, the row that lines up with the text around it. Inline maths is always a
//!    single row (fractions become `a/b`, scripts use Unicode sub/superscript characters where they
//!    exist). Display maths is laid out in two dimensions: fraction bars, limits above and below
//!    `∑`, brackets that grow with their contents, aligned rows, matrices.
//!
//! The grid is then printed as plain strings ([`render_display`], [`render_inline`]) or as styled
//! ratatui lines ([`display_lines`], [`inline_spans`]).

use std::fmt;

use ratatui::style::Style;
use ratatui::text::{Line, Span};
use unicode_width::UnicodeWidthChar;

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

/// Why a formula could not be parsed. `pos` is a 0-based character offset into the formula.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MathError {
    pub pos: usize,
    pub message: String,
}

impl fmt::Display for MathError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} (at character {} of the formula)",
            self.message,
            self.pos + 1
        )
    }
}

impl std::error::Error for MathError {}

fn err<T>(pos: usize, message: impl Into<String>) -> Result<T, MathError> {
    Err(MathError {
        pos,
        message: message.into(),
    })
}

// ---------------------------------------------------------------------------------------------
// The syntax tree
// ---------------------------------------------------------------------------------------------

/// One piece of a formula.
#[derive(Debug, Clone, PartialEq)]
pub enum Node {
    /// An ordinary symbol: a letter, a digit, `∇`, `∞`...
    Ord(String),
    /// A binary operator (`+`, `×`, `·`): spaced on both sides unless it is a sign (`-x`).
    Bin(String),
    /// A relation (`=`, `≤`, `∈`, `→`): spaced on both sides.
    Rel(String),
    /// Punctuation (`,` `;`): followed by a space.
    Punct(String),
    /// An opening bracket that does not grow.
    Open(String),
    /// A closing bracket that does not grow.
    Close(String),
    /// A named operator like `log` or `max`. With `limits`, display-mode subscripts go below it.
    Func {
        name: String,
        limits: bool,
    },
    /// A large operator (`∑`, `∏`, `∫`). With `limits`, display-mode scripts go above and below.
    BigOp {
        sym: String,
        limits: bool,
    },
    /// A sequence of nodes laid out left to right.
    Row(Vec<Node>),
    Frac(Box<Node>, Box<Node>),
    Sqrt {
        index: Option<Box<Node>>,
        body: Box<Node>,
    },
    Scripts {
        base: Box<Node>,
        sub: Option<Box<Node>>,
        sup: Option<Box<Node>>,
    },
    /// `\underset{under}{base}` (and the `E` of `\underE`).
    Under {
        base: Box<Node>,
        under: Box<Node>,
    },
    /// `\overset{over}{base}`.
    Over {
        base: Box<Node>,
        over: Box<Node>,
    },
    Accent {
        accent: Accent,
        body: Box<Node>,
    },
    /// `\left( ... \right)`: brackets as tall as their contents. An empty string is `\left.`.
    Delimited {
        left: String,
        body: Box<Node>,
        right: String,
    },
    /// Upright words from `\text{...}`, spaces kept.
    Text(String),
    /// `\mathbf` / `\boldsymbol`: shown bold where the terminal can.
    Bold(Box<Node>),
    /// Explicit horizontal space, in terminal columns.
    Space(usize),
    /// Lines separated by `\\` outside an environment (for example a two-line subscript).
    Stack(Vec<Node>),
    /// `\begin{aligned}` and friends: rows of `&`-separated cells.
    Env {
        kind: EnvKind,
        rows: Vec<Vec<Node>>,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accent {
    Hat,
    Bar,
    Tilde,
    Overline,
    Vec,
    Dot,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnvKind {
    Aligned,
    Cases,
    BMatrix,
    PMatrix,
}

impl EnvKind {
    fn from_name(name: &str) -> Option<EnvKind> {
        match name {
            "aligned" | "align*" | "align" => Some(EnvKind::Aligned),
            "cases" => Some(EnvKind::Cases),
            "bmatrix" => Some(EnvKind::BMatrix),
            "pmatrix" => Some(EnvKind::PMatrix),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Tokens
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    /// `\name` or `\` followed by one non-letter (`\,`, `\{`, `\\`).
    Cmd(String),
    Char(char),
    Open,
    Close,
    Sub,
    Sup,
    Amp,
    Space,
}

fn tokenize(src: &str) -> Result<Vec<(Tok, usize)>, MathError> {
    let chars: Vec<char> = src.chars().collect();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        i += 1;
        let tok = match c {
            '\\' => {
                let Some(&next) = chars.get(i) else {
                    return err(start, "a lone backslash at the end of the formula");
                };
                if next.is_ascii_alphabetic() {
                    let mut name = String::new();
                    while let Some(&ch) = chars.get(i) {
                        if !ch.is_ascii_alphabetic() {
                            break;
                        }
                        name.push(ch);
                        i += 1;
                    }
                    // `align*` is the only starred name in the subset; it is read by `\begin`.
                    Tok::Cmd(name)
                } else {
                    i += 1;
                    Tok::Cmd(next.to_string())
                }
            }
            '{' => Tok::Open,
            '}' => Tok::Close,
            '_' => Tok::Sub,
            '^' => Tok::Sup,
            '&' => Tok::Amp,
            c if c.is_whitespace() => {
                while chars.get(i).is_some_and(|c| c.is_whitespace()) {
                    i += 1;
                }
                Tok::Space
            }
            c => Tok::Char(c),
        };
        toks.push((tok, start));
    }
    Ok(toks)
}

// ---------------------------------------------------------------------------------------------
// Symbol tables
// ---------------------------------------------------------------------------------------------

fn greek(name: &str) -> Option<&'static str> {
    Some(match name {
        "alpha" => "α",
        "beta" => "β",
        "gamma" => "γ",
        "delta" => "δ",
        "epsilon" => "ϵ",
        "varepsilon" => "ε",
        "zeta" => "ζ",
        "eta" => "η",
        "theta" => "θ",
        "vartheta" => "ϑ",
        "iota" => "ι",
        "kappa" => "κ",
        "lambda" => "λ",
        "mu" => "μ",
        "nu" => "ν",
        "xi" => "ξ",
        "pi" => "π",
        "rho" => "ρ",
        "sigma" => "σ",
        "tau" => "τ",
        "upsilon" => "υ",
        "phi" => "ϕ",
        "varphi" => "φ",
        "chi" => "χ",
        "psi" => "ψ",
        "omega" => "ω",
        "Gamma" => "Γ",
        "Delta" => "Δ",
        "Theta" => "Θ",
        "Lambda" => "Λ",
        "Xi" => "Ξ",
        "Pi" => "Π",
        "Sigma" => "Σ",
        "Phi" => "Φ",
        "Psi" => "Ψ",
        "Omega" => "Ω",
        _ => return None,
    })
}

/// Commands that stand for a single symbol, with the kind of node they make.
fn symbol(name: &str) -> Option<Node> {
    let ord = |s: &str| Some(Node::Ord(s.to_string()));
    let bin = |s: &str| Some(Node::Bin(s.to_string()));
    let rel = |s: &str| Some(Node::Rel(s.to_string()));
    if let Some(g) = greek(name) {
        return ord(g);
    }
    match name {
        "nabla" => ord("∇"),
        "partial" => ord("∂"),
        "infty" => ord("∞"),
        "forall" => ord("∀"),
        "exists" => ord("∃"),
        "top" => ord("⊤"),
        "intercal" => ord("⊺"),
        "ell" => ord("ℓ"),
        "prime" => ord("′"),
        "emptyset" => ord("∅"),
        "neg" => ord("¬"),
        "ldots" | "dots" => ord("…"),
        "cdots" => ord("⋯"),
        "|" => ord("‖"),
        "cdot" => bin("·"),
        "times" => bin("×"),
        "odot" => bin("⊙"),
        "otimes" => bin("⊗"),
        "pm" => bin("±"),
        "circ" => bin("∘"),
        "star" => bin("⋆"),
        "cup" => bin("∪"),
        "cap" => bin("∩"),
        "land" => bin("∧"),
        "lor" => bin("∨"),
        "leq" | "le" => rel("≤"),
        "geq" | "ge" => rel("≥"),
        "neq" => rel("≠"),
        "approx" => rel("≈"),
        "propto" => rel("∝"),
        "sim" => rel("∼"),
        "doteq" => rel("≐"),
        "equiv" => rel("≡"),
        "to" | "rightarrow" => rel("→"),
        "leftarrow" | "gets" => rel("←"),
        "Rightarrow" => rel("⇒"),
        "Leftarrow" => rel("⇐"),
        "mapsto" => rel("↦"),
        "mid" => rel("|"),
        "in" => rel("∈"),
        "notin" => rel("∉"),
        "subset" => rel("⊂"),
        "subseteq" => rel("⊆"),
        "langle" => Some(Node::Open("⟨".into())),
        "rangle" => Some(Node::Close("⟩".into())),
        "lceil" => Some(Node::Open("⌈".into())),
        "rceil" => Some(Node::Close("⌉".into())),
        "lfloor" => Some(Node::Open("⌊".into())),
        "rfloor" => Some(Node::Close("⌋".into())),
        "{" => Some(Node::Open("{".into())),
        "}" => Some(Node::Close("}".into())),
        "," | ":" | ";" | " " => Some(Node::Space(1)),
        "!" => Some(Node::Space(0)),
        "quad" => Some(Node::Space(2)),
        "qquad" => Some(Node::Space(4)),
        _ => None,
    }
}

/// The characters allowed as-is in maths, and what they become.
fn plain_char(c: char) -> Option<Node> {
    let s = c.to_string();
    Some(match c {
        c if c.is_ascii_alphanumeric() => Node::Ord(s),
        // Letters typed directly in Unicode (θ) do no harm, so they are allowed too.
        c if !c.is_ascii() && c.is_alphabetic() => Node::Ord(s),
        '+' => Node::Bin("+".into()),
        '-' => Node::Bin("−".into()),
        '*' => Node::Bin("*".into()),
        '=' | '<' | '>' | ':' => Node::Rel(s),
        ',' | ';' => Node::Punct(s),
        '(' | '[' => Node::Open(s),
        ')' | ']' => Node::Close(s),
        '/' | '|' | '.' | '!' => Node::Ord(s),
        '\'' => Node::Ord("′".into()),
        '~' => Node::Space(1),
        _ => return None,
    })
}

/// Delimiters accepted after `\left`, `\right`, `\big` and `\Big`.
fn delimiter(tok: &Tok) -> Option<&'static str> {
    Some(match tok {
        Tok::Char('(') => "(",
        Tok::Char(')') => ")",
        Tok::Char('[') => "[",
        Tok::Char(']') => "]",
        Tok::Char('|') => "|",
        Tok::Char('.') => "",
        Tok::Char('/') => "/",
        Tok::Cmd(c) => match c.as_str() {
            "{" => "{",
            "}" => "}",
            "|" => "‖",
            "langle" => "⟨",
            "rangle" => "⟩",
            "lceil" => "⌈",
            "rceil" => "⌉",
            "lfloor" => "⌊",
            "rfloor" => "⌋",
            _ => return None,
        },
        _ => return None,
    })
}

fn blackboard(c: char) -> Option<char> {
    Some(match c {
        'C' => 'ℂ',
        'H' => 'ℍ',
        'N' => 'ℕ',
        'P' => 'ℙ',
        'Q' => 'ℚ',
        'R' => 'ℝ',
        'Z' => 'ℤ',
        'A'..='Z' => char::from_u32(0x1D538 + (c as u32 - 'A' as u32))?,
        '1' => '𝟙',
        _ => return None,
    })
}

fn calligraphic(c: char) -> Option<char> {
    Some(match c {
        'B' => 'ℬ',
        'E' => 'ℰ',
        'F' => 'ℱ',
        'H' => 'ℋ',
        'I' => 'ℐ',
        'L' => 'ℒ',
        'M' => 'ℳ',
        'R' => 'ℛ',
        'A'..='Z' => char::from_u32(0x1D49C + (c as u32 - 'A' as u32))?,
        _ => return None,
    })
}

/// Unicode subscript form of a character, where one exists.
fn subscript_char(c: char) -> Option<char> {
    Some(match c {
        '0'..='9' => char::from_u32(0x2080 + (c as u32 - '0' as u32))?,
        '+' => '₊',
        '−' | '-' => '₋',
        '=' => '₌',
        '(' => '₍',
        ')' => '₎',
        'a' => 'ₐ',
        'e' => 'ₑ',
        'h' => 'ₕ',
        'i' => 'ᵢ',
        'j' => 'ⱼ',
        'k' => 'ₖ',
        'l' => 'ₗ',
        'm' => 'ₘ',
        'n' => 'ₙ',
        'o' => 'ₒ',
        'p' => 'ₚ',
        'r' => 'ᵣ',
        's' => 'ₛ',
        't' => 'ₜ',
        'u' => 'ᵤ',
        'v' => 'ᵥ',
        'x' => 'ₓ',
        'β' => 'ᵦ',
        'γ' => 'ᵧ',
        'ρ' => 'ᵨ',
        'φ' | 'ϕ' => 'ᵩ',
        'χ' => 'ᵪ',
        _ => return None,
    })
}

/// Unicode superscript form of a character, where one exists.
fn superscript_char(c: char) -> Option<char> {
    Some(match c {
        '0' => '⁰',
        '1' => '¹',
        '2' => '²',
        '3' => '³',
        '4'..='9' => char::from_u32(0x2074 + (c as u32 - '4' as u32))?,
        '+' => '⁺',
        '−' | '-' => '⁻',
        '=' => '⁼',
        '(' => '⁽',
        ')' => '⁾',
        '*' => '*',
        '′' => '′',
        '⊤' | '⊺' => 'ᵀ',
        'a' => 'ᵃ',
        'b' => 'ᵇ',
        'c' => 'ᶜ',
        'd' => 'ᵈ',
        'e' => 'ᵉ',
        'f' => 'ᶠ',
        'g' => 'ᵍ',
        'h' => 'ʰ',
        'i' => 'ⁱ',
        'j' => 'ʲ',
        'k' => 'ᵏ',
        'l' => 'ˡ',
        'm' => 'ᵐ',
        'n' => 'ⁿ',
        'o' => 'ᵒ',
        'p' => 'ᵖ',
        'r' => 'ʳ',
        's' => 'ˢ',
        't' => 'ᵗ',
        'u' => 'ᵘ',
        'v' => 'ᵛ',
        'w' => 'ʷ',
        'x' => 'ˣ',
        'y' => 'ʸ',
        'z' => 'ᶻ',
        'A' => 'ᴬ',
        'B' => 'ᴮ',
        'D' => 'ᴰ',
        'E' => 'ᴱ',
        'G' => 'ᴳ',
        'H' => 'ᴴ',
        'I' => 'ᴵ',
        'J' => 'ᴶ',
        'K' => 'ᴷ',
        'L' => 'ᴸ',
        'M' => 'ᴹ',
        'N' => 'ᴺ',
        'O' => 'ᴼ',
        'P' => 'ᴾ',
        'R' => 'ᴿ',
        'T' => 'ᵀ',
        'U' => 'ᵁ',
        'V' => 'ⱽ',
        'W' => 'ᵂ',
        'α' => 'ᵅ',
        'β' => 'ᵝ',
        'γ' => 'ᵞ',
        'δ' => 'ᵟ',
        'ε' | 'ϵ' => 'ᵋ',
        'θ' => 'ᶿ',
        'φ' | 'ϕ' => 'ᵠ',
        'χ' => 'ᵡ',
        _ => return None,
    })
}

// ---------------------------------------------------------------------------------------------
// The parser
// ---------------------------------------------------------------------------------------------

/// What ends the sequence being parsed.
#[derive(Debug, Clone, PartialEq)]
enum End {
    /// The end of the whole formula.
    Eof,
    /// A closing `}`.
    Brace,
    /// `\right`.
    Right,
    /// `\end{name}`.
    Env(String),
}

/// Rows of cells of nodes: what `&` and `\\` split a sequence into.
type Table = Vec<Vec<Vec<Node>>>;

struct Parser {
    toks: Vec<(Tok, usize)>,
    i: usize,
    len: usize,
}

/// Parse a formula into its syntax tree.
pub fn parse(src: &str) -> Result<Node, MathError> {
    let toks = tokenize(src)?;
    let mut p = Parser {
        toks,
        i: 0,
        len: src.chars().count(),
    };
    let table = p.parse_table(&End::Eof)?;
    p.table_to_node(table, p.len)
}

impl Parser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.i).map(|(t, _)| t)
    }

    fn pos(&self) -> usize {
        self.toks.get(self.i).map_or(self.len, |(_, p)| *p)
    }

    fn next(&mut self) -> Option<(Tok, usize)> {
        let t = self.toks.get(self.i).cloned();
        if t.is_some() {
            self.i += 1;
        }
        t
    }

    fn skip_spaces(&mut self) {
        while self.peek() == Some(&Tok::Space) {
            self.i += 1;
        }
    }

    /// A table that is allowed only one cell per row: `\\` makes a [`Node::Stack`].
    fn table_to_node(&self, table: Table, pos: usize) -> Result<Node, MathError> {
        let mut rows = Vec::new();
        for row in table {
            if row.len() > 1 {
                return err(
                    pos,
                    "`&` is only allowed inside an environment such as \\begin{aligned}",
                );
            }
            rows.push(Node::Row(row.into_iter().next().unwrap_or_default()));
        }
        Ok(if rows.len() == 1 {
            rows.pop().unwrap_or(Node::Row(Vec::new()))
        } else {
            Node::Stack(rows)
        })
    }

    /// Parse up to (and including) the terminator `end`, splitting on `&` and `\\`.
    fn parse_table(&mut self, end: &End) -> Result<Table, MathError> {
        let mut rows: Table = vec![vec![Vec::new()]];
        loop {
            let pos = self.pos();
            let Some(tok) = self.peek().cloned() else {
                return match end {
                    End::Eof => Ok(rows),
                    End::Brace => err(pos, "a `{` is never closed"),
                    End::Right => err(pos, "\\left without a matching \\right"),
                    End::Env(name) => {
                        err(pos, format!("\\begin{{{name}}} without \\end{{{name}}}"))
                    }
                };
            };
            match &tok {
                Tok::Close => {
                    self.i += 1;
                    if *end == End::Brace {
                        return Ok(rows);
                    }
                    return err(pos, "an unmatched `}`");
                }
                Tok::Amp => {
                    self.i += 1;
                    if let Some(row) = rows.last_mut() {
                        row.push(Vec::new());
                    }
                }
                Tok::Cmd(c) if c == "\\" => {
                    self.i += 1;
                    rows.push(vec![Vec::new()]);
                }
                Tok::Cmd(c) if c == "right" => {
                    if *end == End::Right {
                        self.i += 1;
                        return Ok(rows);
                    }
                    return err(pos, "\\right without a matching \\left");
                }
                Tok::Cmd(c) if c == "end" => {
                    self.i += 1;
                    let name = self.env_name()?;
                    if *end == End::Env(name.clone()) {
                        return Ok(rows);
                    }
                    return err(pos, format!("\\end{{{name}}} without a matching \\begin"));
                }
                Tok::Space => self.i += 1,
                _ => {
                    let node = self.parse_scripted()?;
                    if let Some(cell) = rows.last_mut().and_then(|r| r.last_mut()) {
                        cell.push(node);
                    }
                }
            }
        }
    }

    /// An atom followed by any `_`, `^` and `'`.
    fn parse_scripted(&mut self) -> Result<Node, MathError> {
        let base = match self.peek() {
            // A script with nothing before it (`^2` at the start, or `{}_a`).
            Some(Tok::Sub) | Some(Tok::Sup) => Node::Row(Vec::new()),
            _ => self.parse_atom()?,
        };
        let mut sub: Option<Node> = None;
        let mut sup: Option<Vec<Node>> = None;
        loop {
            let pos = self.pos();
            match self.peek() {
                Some(Tok::Sub) => {
                    self.i += 1;
                    if sub.is_some() {
                        return err(pos, "a double subscript (write x_{ab}, not x_a_b)");
                    }
                    sub = Some(self.parse_arg()?);
                }
                Some(Tok::Sup) => {
                    self.i += 1;
                    let arg = self.parse_arg()?;
                    match &mut sup {
                        // `f'^2`: the prime and the 2 share one superscript.
                        Some(v) if v.iter().all(|n| *n == Node::Ord("′".into())) => v.push(arg),
                        Some(_) => {
                            return err(pos, "a double superscript (write x^{ab}, not x^a^b)")
                        }
                        None => sup = Some(vec![arg]),
                    }
                }
                Some(Tok::Char('\'')) => {
                    self.i += 1;
                    sup.get_or_insert_with(Vec::new).push(Node::Ord("′".into()));
                }
                _ => break,
            }
        }
        if sub.is_none() && sup.is_none() {
            return Ok(base);
        }
        let sup = sup.map(|mut v| {
            if v.len() == 1 {
                v.pop().unwrap_or(Node::Row(Vec::new()))
            } else {
                Node::Row(v)
            }
        });
        Ok(Node::Scripts {
            base: Box::new(base),
            sub: sub.map(Box::new),
            sup: sup.map(Box::new),
        })
    }

    /// The argument of a command or a script: a `{...}` group, or one atom.
    fn parse_arg(&mut self) -> Result<Node, MathError> {
        self.skip_spaces();
        let pos = self.pos();
        match self.peek() {
            Some(Tok::Open) => {
                self.i += 1;
                let table = self.parse_table(&End::Brace)?;
                self.table_to_node(table, pos)
            }
            None => err(pos, "an argument is missing at the end of the formula"),
            Some(Tok::Close) => err(pos, "an argument is missing before `}`"),
            _ => self.parse_atom(),
        }
    }

    /// The raw text inside a `{...}` group (for `\text`, `\operatorname`, `\begin`).
    fn raw_group(&mut self) -> Result<String, MathError> {
        self.skip_spaces();
        let pos = self.pos();
        match self.next() {
            Some((Tok::Open, _)) => {}
            Some((Tok::Char(c), _)) => return Ok(c.to_string()),
            _ => return err(pos, "expected a `{...}` group"),
        }
        let mut out = String::new();
        let mut depth = 0usize;
        loop {
            let pos = self.pos();
            let Some((tok, _)) = self.next() else {
                return err(pos, "a `{` is never closed");
            };
            match tok {
                Tok::Open => {
                    depth += 1;
                }
                Tok::Close if depth == 0 => return Ok(out),
                Tok::Close => depth -= 1,
                Tok::Char(c) => out.push(c),
                Tok::Space => out.push(' '),
                Tok::Sub => out.push('_'),
                Tok::Sup => out.push('^'),
                Tok::Amp => out.push('&'),
                Tok::Cmd(c) => match c.as_str() {
                    "{" | "}" | "_" | "&" | "%" | "$" | "#" => out.push_str(&c),
                    " " | "," | ";" | ":" => out.push(' '),
                    other => {
                        return err(
                            pos,
                            format!("\\{other} is not allowed inside \\text{{...}}"),
                        )
                    }
                },
            }
        }
    }

    fn env_name(&mut self) -> Result<String, MathError> {
        let pos = self.pos();
        let name = self.raw_group()?;
        if EnvKind::from_name(&name).is_none() {
            return err(pos, format!("unknown environment `{name}`"));
        }
        Ok(name)
    }

    fn parse_delim(&mut self, after: &str) -> Result<String, MathError> {
        self.skip_spaces();
        let pos = self.pos();
        match self.next() {
            Some((tok, _)) => match delimiter(&tok) {
                Some(d) => Ok(d.to_string()),
                None => err(pos, format!("\\{after} must be followed by a bracket")),
            },
            None => err(pos, format!("\\{after} must be followed by a bracket")),
        }
    }

    /// Letters transformed by `\mathbb` or `\mathcal`.
    fn letter_font(
        &mut self,
        name: &str,
        map: fn(char) -> Option<char>,
    ) -> Result<Node, MathError> {
        let pos = self.pos();
        let text = self.raw_group()?;
        let mut out = String::new();
        for c in text.chars().filter(|c| !c.is_whitespace()) {
            match map(c) {
                Some(m) => out.push(m),
                None => return err(pos, format!("\\{name}{{{c}}} is not supported")),
            }
        }
        Ok(Node::Ord(out))
    }

    fn parse_atom(&mut self) -> Result<Node, MathError> {
        let pos = self.pos();
        let Some((tok, _)) = self.next() else {
            return err(pos, "unexpected end of the formula");
        };
        match tok {
            Tok::Open => {
                let table = self.parse_table(&End::Brace)?;
                self.table_to_node(table, pos)
            }
            Tok::Char(c) => match plain_char(c) {
                Some(node) => Ok(node),
                None => err(
                    pos,
                    format!("the character `{c}` is not supported in maths"),
                ),
            },
            Tok::Cmd(name) => self.parse_command(&name, pos),
            Tok::Close => err(pos, "an unmatched `}`"),
            Tok::Sub | Tok::Sup => err(pos, "a script without a base"),
            Tok::Amp => err(pos, "`&` outside an environment"),
            Tok::Space => Ok(Node::Row(Vec::new())),
        }
    }

    fn parse_command(&mut self, name: &str, pos: usize) -> Result<Node, MathError> {
        if let Some(node) = symbol(name) {
            return Ok(node);
        }
        let boxed = |n: Node| Box::new(n);
        Ok(match name {
            "frac" | "dfrac" | "tfrac" => {
                let num = self.parse_arg()?;
                let den = self.parse_arg()?;
                Node::Frac(boxed(num), boxed(den))
            }
            "sqrt" => {
                self.skip_spaces();
                let index = if self.peek() == Some(&Tok::Char('[')) {
                    self.i += 1;
                    let mut nodes = Vec::new();
                    loop {
                        let p = self.pos();
                        match self.peek() {
                            Some(Tok::Char(']')) => {
                                self.i += 1;
                                break;
                            }
                            None => return err(p, "\\sqrt[ without a closing ]"),
                            Some(Tok::Space) => self.i += 1,
                            _ => nodes.push(self.parse_scripted()?),
                        }
                    }
                    Some(boxed(Node::Row(nodes)))
                } else {
                    None
                };
                let body = self.parse_arg()?;
                Node::Sqrt {
                    index,
                    body: boxed(body),
                }
            }
            "sum" => Node::BigOp {
                sym: "∑".into(),
                limits: true,
            },
            "prod" => Node::BigOp {
                sym: "∏".into(),
                limits: true,
            },
            "int" => Node::BigOp {
                sym: "∫".into(),
                limits: false,
            },
            "lim" | "max" | "min" | "sup" | "inf" | "det" | "Pr" => Node::Func {
                name: name.to_string(),
                limits: true,
            },
            "log" | "exp" | "arg" => Node::Func {
                name: name.to_string(),
                limits: false,
            },
            "operatorname" => {
                let text = self.raw_group()?;
                Node::Func {
                    name: text.trim().to_string(),
                    limits: false,
                }
            }
            "text" => Node::Text(self.raw_group()?),
            "mathrm" => self.parse_arg()?,
            "mathbf" | "boldsymbol" => Node::Bold(boxed(self.parse_arg()?)),
            "mathbb" => self.letter_font(name, blackboard)?,
            "mathcal" => self.letter_font(name, calligraphic)?,
            "underE" => {
                let sub = self.parse_arg()?;
                let body = self.parse_arg()?;
                Node::Row(vec![
                    Node::Under {
                        base: boxed(Node::Ord("𝔼".into())),
                        under: boxed(sub),
                    },
                    Node::Delimited {
                        left: "[".into(),
                        body: boxed(body),
                        right: "]".into(),
                    },
                ])
            }
            "underset" | "overset" => {
                let script = self.parse_arg()?;
                let base = self.parse_arg()?;
                if name == "underset" {
                    Node::Under {
                        base: boxed(base),
                        under: boxed(script),
                    }
                } else {
                    Node::Over {
                        base: boxed(base),
                        over: boxed(script),
                    }
                }
            }
            "hat" | "bar" | "tilde" | "overline" | "vec" | "dot" => {
                let accent = match name {
                    "hat" => Accent::Hat,
                    "bar" => Accent::Bar,
                    "tilde" => Accent::Tilde,
                    "overline" => Accent::Overline,
                    "vec" => Accent::Vec,
                    _ => Accent::Dot,
                };
                Node::Accent {
                    accent,
                    body: boxed(self.parse_arg()?),
                }
            }
            "left" => {
                let left = self.parse_delim("left")?;
                let table = self.parse_table(&End::Right)?;
                let body = self.table_to_node(table, pos)?;
                let right = self.parse_delim("right")?;
                Node::Delimited {
                    left,
                    body: boxed(body),
                    right,
                }
            }
            "big" | "Big" => {
                let d = self.parse_delim(name)?;
                match d.as_str() {
                    "(" | "[" | "{" | "⟨" | "⌈" | "⌊" => Node::Open(d),
                    ")" | "]" | "}" | "⟩" | "⌉" | "⌋" => Node::Close(d),
                    _ => Node::Ord(d),
                }
            }
            "begin" => {
                let env_name = self.env_name()?;
                let kind = EnvKind::from_name(&env_name).unwrap_or(EnvKind::Aligned);
                let table = self.parse_table(&End::Env(env_name))?;
                let mut rows: Vec<Vec<Node>> = table
                    .into_iter()
                    .map(|row| row.into_iter().map(Node::Row).collect())
                    .collect();
                // A trailing `\\` leaves an empty last row; LaTeX ignores it, so do we.
                if rows.len() > 1
                    && rows
                        .last()
                        .is_some_and(|r| r.len() == 1 && r[0] == Node::Row(Vec::new()))
                {
                    rows.pop();
                }
                Node::Env { kind, rows }
            }
            "right" => return err(pos, "\\right without a matching \\left"),
            "end" => return err(pos, "\\end without a matching \\begin"),
            other => return err(pos, format!("unknown command \\{other}")),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// The layout grid
// ---------------------------------------------------------------------------------------------

/// What a cell of the layout is, so the styled output can colour it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// Letters, digits and ordinary symbols.
    Ord,
    /// Operators and relations.
    Op,
    /// Named functions (`log`, `max`).
    Func,
    /// `\text{...}`.
    Text,
    /// Brackets, fraction bars, radicals.
    Frame,
    /// Bold letters.
    Bold,
    /// Blank space.
    Blank,
}

#[derive(Debug, Clone, PartialEq)]
struct Cell {
    /// One grapheme (a character plus any combining accents), or "" for the right half of a
    /// double-width character.
    sym: String,
    class: Class,
}

impl Cell {
    fn blank() -> Cell {
        Cell {
            sym: " ".into(),
            class: Class::Blank,
        }
    }
}

/// A rectangle of cells with a baseline row.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    rows: Vec<Vec<Cell>>,
    width: usize,
    baseline: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Align {
    Left,
    Center,
    Right,
}

impl Grid {
    fn empty() -> Grid {
        Grid {
            rows: vec![Vec::new()],
            width: 0,
            baseline: 0,
        }
    }

    /// A blank grid of the given size.
    fn blank(width: usize, height: usize, baseline: usize) -> Grid {
        Grid {
            rows: vec![vec![Cell::blank(); width]; height.max(1)],
            width,
            baseline,
        }
    }

    /// One row of text.
    fn text(s: &str, class: Class) -> Grid {
        let mut cells: Vec<Cell> = Vec::new();
        for c in s.chars() {
            let w = c.width().unwrap_or(0);
            if w == 0 {
                // A combining accent joins the previous character.
                match cells.iter_mut().rev().find(|cell| !cell.sym.is_empty()) {
                    Some(prev) => prev.sym.push(c),
                    None => cells.push(Cell {
                        sym: format!(" {c}"),
                        class,
                    }),
                }
                continue;
            }
            let class = if c == ' ' { Class::Blank } else { class };
            cells.push(Cell {
                sym: c.to_string(),
                class,
            });
            for _ in 1..w {
                cells.push(Cell {
                    sym: String::new(),
                    class,
                });
            }
        }
        let width = cells.len();
        Grid {
            rows: vec![cells],
            width,
            baseline: 0,
        }
    }

    fn height(&self) -> usize {
        self.rows.len()
    }

    /// Rows below the baseline.
    fn depth(&self) -> usize {
        self.height() - self.baseline - 1
    }

    /// The grid as one string per row, trailing blanks removed.
    pub fn to_strings(&self) -> Vec<String> {
        self.rows
            .iter()
            .map(|row| {
                let s: String = row.iter().map(|c| c.sym.as_str()).collect();
                s.trim_end().to_string()
            })
            .collect()
    }

    /// The row as a plain string (for inline maths, which has one row).
    fn flat(&self) -> String {
        self.to_strings().join(" ")
    }

    /// Width in terminal columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Overwrite part of this grid with `other`, its top-left corner at (row, col).
    fn blit(&mut self, other: &Grid, row: usize, col: usize) {
        for (r, cells) in other.rows.iter().enumerate() {
            for (c, cell) in cells.iter().enumerate() {
                if let Some(target) = self.rows.get_mut(row + r).and_then(|x| x.get_mut(col + c)) {
                    *target = cell.clone();
                }
            }
        }
    }

    /// Place grids side by side, lining up their baselines.
    fn hcat(items: &[Grid]) -> Grid {
        let above = items.iter().map(|g| g.baseline).max().unwrap_or(0);
        let below = items.iter().map(|g| g.depth()).max().unwrap_or(0);
        let width = items.iter().map(|g| g.width).sum();
        let mut out = Grid::blank(width, above + below + 1, above);
        let mut col = 0;
        for g in items {
            out.blit(g, above - g.baseline, col);
            col += g.width;
        }
        out
    }

    /// Stack grids on top of each other, each aligned within the widest; `baseline` is the row of
    /// the result that lines up with surrounding text.
    fn vstack(items: &[Grid], align: Align, baseline: usize) -> Grid {
        let width = items.iter().map(|g| g.width).max().unwrap_or(0);
        let height: usize = items.iter().map(|g| g.height()).sum();
        let mut out = Grid::blank(width, height, baseline.min(height.saturating_sub(1)));
        let mut row = 0;
        for g in items {
            let col = match align {
                Align::Left => 0,
                Align::Center => (width - g.width) / 2,
                Align::Right => width - g.width,
            };
            out.blit(g, row, col);
            row += g.height();
        }
        out
    }

    /// Columns `start..end` of the grid.
    fn columns(&self, start: usize, end: usize) -> Grid {
        let end = end.min(self.width);
        let start = start.min(end);
        Grid {
            rows: self
                .rows
                .iter()
                .map(|r| {
                    (start..end)
                        .map(|c| r.get(c).cloned().unwrap_or_else(Cell::blank))
                        .collect()
                })
                .collect(),
            width: end - start,
            baseline: self.baseline,
        }
    }

    /// Whether column `col` holds the right half of a double-width character in some row.
    fn starts_inside_a_char(&self, col: usize) -> bool {
        self.rows
            .iter()
            .any(|r| r.get(col).is_some_and(|c| c.sym.is_empty()))
    }

    /// Widen to `width`, placing the content by `align`.
    fn pad_to(&self, width: usize, align: Align) -> Grid {
        if width <= self.width {
            return self.clone();
        }
        let mut out = Grid::blank(width, self.height(), self.baseline);
        let col = match align {
            Align::Left => 0,
            Align::Center => (width - self.width) / 2,
            Align::Right => width - self.width,
        };
        out.blit(self, 0, col);
        out
    }

    /// A vertical strip of one character per row.
    fn column(chars: &[String], class: Class, baseline: usize) -> Grid {
        Grid {
            rows: chars
                .iter()
                .map(|c| {
                    vec![Cell {
                        sym: c.clone(),
                        class,
                    }]
                })
                .collect(),
            width: 1,
            baseline,
        }
    }

    /// If the grid is one row of characters that all have sub- (or super-) script forms, the
    /// converted string.
    fn to_script_chars(&self, map: fn(char) -> Option<char>) -> Option<String> {
        if self.height() != 1 || self.width == 0 {
            return None;
        }
        let mut out = String::new();
        for cell in &self.rows[0] {
            let mut chars = cell.sym.chars();
            let c = chars.next()?;
            if chars.next().is_some() {
                return None;
            }
            out.push(map(c)?);
        }
        Some(out)
    }

    /// Whether the grid is one row holding a single word: letters and digits (Unicode
    /// sub/superscript ones included, like the `ₖ` of `θₖ`), with any accents.
    fn is_word(&self) -> bool {
        self.height() == 1
            && self.width > 0
            && self.rows[0].iter().all(|cell| {
                let mut chars = cell.sym.chars();
                match chars.next() {
                    // The right half of a double-width character.
                    None => true,
                    Some(c) => c.is_alphanumeric() && chars.all(|m| m.width() == Some(0)),
                }
            })
    }

    /// Whether the grid ends in a script written after a bare `_` or `^` mark (`∇_θ`), which
    /// would run into a letter that follows it (`∇_θJ` reads as the subscript `θJ`).
    fn ends_in_bare_script(&self) -> bool {
        if self.height() != 1 {
            return false;
        }
        let row = &self.rows[0];
        let Some(mark) = row
            .iter()
            .rposition(|c| c.class == Class::Frame && (c.sym == "_" || c.sym == "^"))
        else {
            return false;
        };
        mark + 1 < row.len()
            && row[mark + 1..]
                .iter()
                .all(|c| !matches!(c.class, Class::Frame | Class::Blank | Class::Op))
    }

    /// Apply a combining accent to every cell (`every`) or only the last one.
    fn with_combining(&self, mark: char, every: bool) -> Grid {
        let mut out = self.clone();
        let last = out.rows[out.baseline]
            .iter()
            .rposition(|c| !c.sym.trim().is_empty());
        for (i, cell) in out.rows[self.baseline].iter_mut().enumerate() {
            let visible = !cell.sym.trim().is_empty();
            if visible && (every || Some(i) == last) {
                cell.sym.push(mark);
            }
        }
        out
    }

    fn restyle(&self, class: Class) -> Grid {
        let mut out = self.clone();
        for cell in out.rows.iter_mut().flatten() {
            if cell.class != Class::Blank {
                cell.class = class;
            }
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Layout
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// One line, for maths inside a paragraph.
    Inline,
    /// Two-dimensional, for display maths.
    Display,
}

/// How a node behaves for spacing, after TeX's atom types.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Ord,
    Op,
    Func,
    Bin,
    Rel,
    Open,
    Close,
    Punct,
    Inner,
    Space,
}

/// Columns of space between two neighbours.
fn gap(prev: Kind, cur: Kind, tight: bool) -> usize {
    use Kind::*;
    if tight {
        // Inside scripts and limits, only names keep a space from what follows.
        return usize::from(matches!((prev, cur), (Func | Op, Ord | Func | Op)));
    }
    match (prev, cur) {
        (Space, _) | (_, Space) => 0,
        (Rel, Rel) => 0,
        (Rel, _) | (_, Rel) => 1,
        (Bin, _) | (_, Bin) => 1,
        (Punct, Close) => 0,
        (Punct, _) => 1,
        (Open, _) | (_, Close) | (_, Punct) => 0,
        (Op, _) => 1,
        (Func, Open) => 0,
        (Func, _) => 1,
        (_, Op) | (_, Func) => 1,
        (Inner, _) | (_, Inner) => 1,
        _ => 0,
    }
}

/// The spacing kinds of a node's left and right edges.
fn kinds(node: &Node, mode: Mode) -> (Kind, Kind) {
    match node {
        Node::Ord(_) | Node::Text(_) | Node::Accent { .. } | Node::Sqrt { .. } => {
            (Kind::Ord, Kind::Ord)
        }
        Node::Bin(_) => (Kind::Bin, Kind::Bin),
        Node::Rel(_) => (Kind::Rel, Kind::Rel),
        Node::Punct(_) => (Kind::Punct, Kind::Punct),
        Node::Open(_) => (Kind::Open, Kind::Open),
        Node::Close(_) => (Kind::Close, Kind::Close),
        Node::Func { .. } => (Kind::Func, Kind::Func),
        Node::BigOp { .. } => (Kind::Op, Kind::Op),
        Node::Space(_) => (Kind::Space, Kind::Space),
        Node::Frac(..) if mode == Mode::Display => (Kind::Inner, Kind::Inner),
        Node::Frac(..) => (Kind::Ord, Kind::Ord),
        Node::Env { .. } | Node::Stack(_) => (Kind::Inner, Kind::Inner),
        Node::Delimited { .. } => (Kind::Open, Kind::Close),
        Node::Bold(b) => kinds(b, mode),
        Node::Scripts { base, .. } => kinds(base, mode),
        Node::Under { base, .. } | Node::Over { base, .. } => kinds(base, mode),
        Node::Row(items) => match (items.first(), items.last()) {
            (Some(first), Some(last)) => (kinds(first, mode).0, kinds(last, mode).1),
            _ => (Kind::Space, Kind::Space),
        },
    }
}

struct Layout {
    mode: Mode,
    /// Scripts and limits: no spaces around operators.
    tight: bool,
}

impl Layout {
    /// The layout for scripts, limits and under/over parts: one line, no operator spacing. Keeping
    /// scripts on one line stops nested scripts from stacking three or four rows high.
    fn tight(&self) -> Layout {
        Layout {
            mode: Mode::Inline,
            tight: true,
        }
    }

    /// A script part. A multi-line [`Node::Stack`] (the subscript of
    /// `\underE{a \sim \pi \\ s' \sim P}{...}`) stays stacked in display mode, lines centred.
    fn script(&self, node: &Node) -> Grid {
        match node {
            Node::Stack(rows) if self.mode == Mode::Display => {
                let t = self.tight();
                let grids: Vec<Grid> = rows.iter().map(|r| t.node(r)).collect();
                Grid::vstack(&grids, Align::Center, 0)
            }
            other => self.tight().node(other),
        }
    }

    fn node(&self, node: &Node) -> Grid {
        match node {
            Node::Ord(s) => Grid::text(s, Class::Ord),
            Node::Bin(s) | Node::Rel(s) => Grid::text(s, Class::Op),
            Node::Punct(s) => Grid::text(s, Class::Ord),
            Node::Open(s) | Node::Close(s) => Grid::text(s, Class::Frame),
            Node::Func { name, .. } => Grid::text(name, Class::Func),
            Node::BigOp { sym, .. } => Grid::text(sym, Class::Op),
            Node::Text(s) => Grid::text(s, Class::Text),
            Node::Space(n) => Grid::blank(*n, 1, 0),
            Node::Bold(b) => self.node(b).restyle(Class::Bold),
            Node::Row(items) => self.row(items, None),
            Node::Frac(num, den) => self.frac(num, den),
            Node::Sqrt { index, body } => self.sqrt(index.as_deref(), body),
            Node::Scripts { base, sub, sup } => self.scripts(base, sub.as_deref(), sup.as_deref()),
            Node::Under { base, under } => self.under_over(base, Some(under), None),
            Node::Over { base, over } => self.under_over(base, None, Some(over)),
            Node::Accent { accent, body } => self.accent(*accent, body),
            Node::Delimited { left, body, right } => {
                let inner = self.node(body);
                let l = delimiter_grid(left, &inner);
                let r = delimiter_grid(right, &inner);
                Grid::hcat(&[l, inner, r])
            }
            Node::Stack(rows) => {
                let grids: Vec<Grid> = rows.iter().map(|r| self.node(r)).collect();
                if self.mode == Mode::Inline {
                    let mut parts = Vec::new();
                    for (i, g) in grids.into_iter().enumerate() {
                        if i > 0 {
                            parts.push(Grid::text(", ", Class::Ord));
                        }
                        parts.push(g);
                    }
                    return Grid::hcat(&parts);
                }
                let h: usize = grids.iter().map(|g| g.height()).sum();
                Grid::vstack(&grids, Align::Center, h.saturating_sub(1) / 2)
            }
            Node::Env { kind, rows } => self.env(*kind, rows),
        }
    }

    /// Lay out a row, spacing neighbours by their kinds. `prev` is the kind of whatever comes
    /// before the row (for cells of an aligned environment).
    fn row(&self, items: &[Node], prev: Option<Kind>) -> Grid {
        let parts = self.row_parts(items, prev);
        let grids: Vec<Grid> = parts.into_iter().map(|p| p.grid).collect();
        if grids.is_empty() {
            return Grid::empty();
        }
        Grid::hcat(&grids)
    }

    /// The grids of a row with the spaces between them, each with whether a line break may
    /// come before it (before a relation or a binary operator, or after a comma) and the node
    /// it was laid out from.
    fn row_parts<'n>(&self, items: &'n [Node], prev: Option<Kind>) -> Vec<Part<'n>> {
        let mut parts: Vec<Part<'n>> = Vec::new();
        let mut prev_kind = prev;
        let mut bare_script_before = false;
        // Whether the piece before ends in a subscript set below the line.
        let mut low_script_before = false;
        // Whether a comma came before, with nothing but spaces since; commas inside plain
        // brackets (the arguments of `P(s, a)`) are not places to break.
        let mut after_punct = false;
        let mut depth = 0usize;
        // The index just past a set written in set-builder form (see [`Layout::set_builder`]).
        let mut skip_to = 0usize;
        for (i, node) in items.iter().enumerate() {
            if i < skip_to {
                continue;
            }
            let set = self.set_builder(items, i);
            let (mut left, mut right) = kinds(node, self.mode);
            if set.is_some() {
                (left, right) = (Kind::Open, Kind::Close);
            }
            // A `+` or `-` with nothing to its left is a sign, not an operator.
            if left == Kind::Bin
                && matches!(
                    prev_kind,
                    None | Some(Kind::Open | Kind::Rel | Kind::Bin | Kind::Punct | Kind::Op)
                )
            {
                left = Kind::Ord;
                right = Kind::Ord;
            }
            let mut g = match set {
                Some((grid, end)) => {
                    skip_to = end;
                    grid
                }
                None => self.node(node),
            };
            // On one line, `\frac{1}{P}\nabla P` would read `1/P∇P`; brackets keep the fraction
            // apart from a neighbour it multiplies: `(1/P)∇P`.
            if self.mode == Mode::Inline && matches!(node, Node::Frac(..)) {
                let next = items.get(i + 1).map(|n| kinds(n, self.mode).0);
                let glued_before = matches!(prev_kind, Some(Kind::Ord | Kind::Close));
                let glued_after =
                    matches!(next, Some(Kind::Ord | Kind::Open | Kind::Func | Kind::Op));
                if glued_before || glued_after {
                    g = Grid::hcat(&[
                        Grid::text("(", Class::Frame),
                        g,
                        Grid::text(")", Class::Frame),
                    ]);
                }
            }
            // A factor after a grown bracket group (`clip(...) A^(π_θₖ)(s, a)`) may also start a
            // line: the product reads on, and a long group leaves little room after it.
            let after_group = depth == 0
                && matches!(left, Kind::Ord | Kind::Func | Kind::Op)
                && matches!(items[..i].last(), Some(Node::Delimited { .. }));
            let breakable = prev_kind.is_some()
                && (matches!(left, Kind::Rel | Kind::Bin)
                    || (after_punct && left != Kind::Space)
                    || after_group);
            if let Some(p) = prev_kind {
                let mut n = gap(p, left, self.tight);
                // `∇_θ J`, not `∇_θJ`: a space ends a bare script before a letter.
                if n == 0 && left == Kind::Ord && bare_script_before {
                    n = 1;
                }
                // `∇ 𝔼` over ` θ τ∼π_θ`: two lowered subscripts side by side would run
                // together (`θτ∼π_θ`); a column keeps them apart.
                if n == 0 && low_script_before && lowered_sub(node, &g) {
                    n = 1;
                }
                if n > 0 {
                    parts.push(Part {
                        grid: Grid::blank(n, 1, 0),
                        breakable: false,
                        node: None,
                    });
                }
            }
            bare_script_before = g.ends_in_bare_script();
            low_script_before = lowered_sub(node, &g);
            match node {
                Node::Open(_) if skip_to <= i => depth += 1,
                Node::Close(_) => depth = depth.saturating_sub(1),
                _ => {}
            }
            after_punct =
                (left == Kind::Punct && depth == 0) || (after_punct && left == Kind::Space);
            parts.push(Part {
                grid: g,
                breakable,
                node: Some(node),
            });
            prev_kind = Some(right);
        }
        parts
    }

    /// A set with a subscript on its closing brace, `\{\tau_i\}_{i=1,\dots,N}`, starting at
    /// `items[start]`, on one line: a subscript without Unicode forms after the brace would read
    /// as plain text (`{τᵢ}_(i=1,…,N)`), so inline maths writes the set in set-builder form,
    /// `{τᵢ : i = 1, …, N}`. The grid and the index just past the set; `None` when `items[start]`
    /// does not open such a set, in display maths (where the subscript is set below the line),
    /// or when the subscript has Unicode forms (`{xᵢ}ᵢ`).
    fn set_builder(&self, items: &[Node], start: usize) -> Option<(Grid, usize)> {
        if self.mode != Mode::Inline || !matches!(&items[start], Node::Open(s) if s == "{") {
            return None;
        }
        let mut depth = 0usize;
        for (j, node) in items.iter().enumerate().skip(start + 1) {
            match node {
                Node::Open(s) if s == "{" => depth += 1,
                Node::Close(s) if s == "}" => {
                    if depth == 0 {
                        return None;
                    }
                    depth -= 1;
                }
                Node::Scripts {
                    base,
                    sub: Some(sub),
                    sup: None,
                } if matches!(base.as_ref(), Node::Close(s) if s == "}") => {
                    if depth > 0 {
                        depth -= 1;
                        continue;
                    }
                    if self
                        .tight()
                        .node(sub)
                        .to_script_chars(subscript_char)
                        .is_some()
                    {
                        return None;
                    }
                    let spaced = Layout {
                        mode: Mode::Inline,
                        tight: false,
                    };
                    let body = spaced.row(&items[start + 1..j], Some(Kind::Open));
                    let cond = spaced.node(sub);
                    let grid = Grid::hcat(&[
                        Grid::text("{", Class::Frame),
                        body,
                        Grid::text(" : ", Class::Op),
                        cond,
                        Grid::text("}", Class::Frame),
                    ]);
                    return Some((grid, j + 1));
                }
                _ => {}
            }
        }
        None
    }

    /// Lay a row out onto `out`, starting new lines (indented by `indent`) where a break is
    /// allowed and the next piece would pass `max` columns. A piece still too wide on a line
    /// of its own is opened up if it is a `\left( ... \right)` group (see
    /// [`Layout::fill_delimited`]).
    fn fill(&self, items: &[Node], prev: Option<Kind>, out: &mut Lines, max: usize, indent: usize) {
        // Segments start where a break is allowed.
        let mut segments: Vec<Vec<Part<'_>>> = vec![Vec::new()];
        for part in self.row_parts(items, prev) {
            if part.breakable {
                segments.push(Vec::new());
            }
            if let Some(seg) = segments.last_mut() {
                seg.push(part);
            }
        }
        for seg in segments {
            let w: usize = seg.iter().map(|p| p.grid.width).sum();
            if out.col + w > max && out.col > indent {
                out.new_line(indent);
            }
            for part in seg {
                match part.node {
                    Some(Node::Delimited { left, body, right })
                        if out.col + part.grid.width > max =>
                    {
                        self.fill_delimited(left, body, right, part.grid, out, max);
                    }
                    _ => out.push(part.grid),
                }
            }
        }
    }

    /// A bracketed group too wide for its line, broken inside: the opening bracket on the
    /// first line, the closing one on the last, each as tall as its own line, and the lines
    /// between indented to just inside the opening bracket. `whole` is the group laid out on
    /// one line, used when its body cannot be broken.
    fn fill_delimited(
        &self,
        left: &str,
        body: &Node,
        right: &str,
        whole: Grid,
        out: &mut Lines,
        max: usize,
    ) {
        const MIN_ROOM: usize = 10;
        let inner_indent = out.col + 1;
        let items = match body {
            Node::Row(items) => items.as_slice(),
            other => std::slice::from_ref(other),
        };
        // One column stays free on every line for the closing bracket.
        if inner_indent + MIN_ROOM + 1 > max {
            out.push(whole);
            return;
        }
        let mut inner = Lines::starting_at(inner_indent);
        self.fill(items, Some(Kind::Open), &mut inner, max - 1, inner_indent);
        let mut lines = inner.into_lines();
        if lines.len() < 2 {
            out.push(whole);
            return;
        }
        let last = lines.pop().unwrap_or_else(Grid::empty);
        let mut lines = lines.into_iter();
        if let Some(first) = lines.next() {
            out.push(Grid::hcat(&[delimiter_grid(left, &first), first]));
        }
        for line in lines {
            out.new_line(0);
            out.push(line);
        }
        out.new_line(0);
        let close = delimiter_grid(right, &last);
        out.push(Grid::hcat(&[last, close]));
    }

    /// An aligned environment whose rows are too wide, as lines: each right-hand side is
    /// broken onto further lines, indented past the alignment column. `None` when the
    /// environment has more than one alignment point per row (it is then left to
    /// [`fit_by_cutting`]).
    fn aligned_broken(&self, rows: &[Vec<Node>], max: usize) -> Option<Vec<Grid>> {
        if rows.iter().any(|r| r.len() > 2) {
            return None;
        }
        let lhs: Vec<Grid> = rows
            .iter()
            .map(|r| r.first().map_or_else(Grid::empty, |c| self.cell(c, None)))
            .collect();
        let lhs_w = lhs.iter().map(|g| g.width).max().unwrap_or(0);
        let tall = rows
            .iter()
            .flatten()
            .any(|c| self.cell(c, None).height() > 1);
        let mut lines: Vec<Grid> = Vec::new();
        for (i, (row, left)) in rows.iter().zip(&lhs).enumerate() {
            if i > 0 && tall {
                lines.push(Grid::blank(0, 1, 0));
            }
            let mut out = Lines::starting_at(0);
            out.push(left.pad_to(lhs_w, Align::Right));
            if let Some(rhs) = row.get(1) {
                let items = match rhs {
                    Node::Row(items) => items.as_slice(),
                    other => std::slice::from_ref(other),
                };
                self.fill(items, Some(Kind::Ord), &mut out, max, lhs_w + 4);
            }
            lines.extend(out.into_lines());
        }
        Some(lines)
    }

    fn frac(&self, num: &Node, den: &Node) -> Grid {
        if self.mode == Mode::Inline {
            let wrap = |n: &Node| {
                let g = self.node(n);
                if needs_parens(n) {
                    Grid::hcat(&[
                        Grid::text("(", Class::Frame),
                        g,
                        Grid::text(")", Class::Frame),
                    ])
                } else {
                    g
                }
            };
            return Grid::hcat(&[wrap(num), Grid::text("/", Class::Op), wrap(den)]);
        }
        let n = self.node(num);
        let d = self.node(den);
        let width = n.width.max(d.width) + 2;
        let bar = Grid::text(&"─".repeat(width), Class::Frame);
        let nh = n.height();
        Grid::vstack(
            &[
                n.pad_to(width, Align::Center),
                bar,
                d.pad_to(width, Align::Center),
            ],
            Align::Center,
            nh,
        )
    }

    fn sqrt(&self, index: Option<&Node>, body: &Node) -> Grid {
        let b = self.node(body);
        let prefix = index.map(|i| {
            let g = self.tight().node(i);
            match g.to_script_chars(superscript_char) {
                Some(s) => Grid::text(&s, Class::Ord),
                None => Grid::hcat(&[g, Grid::text("^", Class::Ord)]),
            }
        });
        let rad = if self.mode == Mode::Inline {
            let inner = if needs_parens(body) {
                Grid::hcat(&[
                    Grid::text("(", Class::Frame),
                    b,
                    Grid::text(")", Class::Frame),
                ])
            } else {
                b
            };
            Grid::hcat(&[Grid::text("√", Class::Frame), inner])
        } else if b.height() == 1 {
            // ___
            // √x+1
            let top = Grid::text(&format!(" {}", "_".repeat(b.width)), Class::Frame);
            let bottom = Grid::hcat(&[Grid::text("√", Class::Frame), b]);
            Grid::vstack(&[top, bottom], Align::Left, 1)
        } else {
            //  ┌────
            //  │ a
            // ╲│ b
            let h = b.height();
            let mut left = vec![" ".to_string()];
            left.extend((0..h).map(|i| if i + 1 == h { "╲" } else { " " }.to_string()));
            let mut bar = vec!["┌".to_string()];
            bar.extend((0..h).map(|_| "│".to_string()));
            let top = Grid::text(&"─".repeat(b.width), Class::Frame);
            let body_col = Grid::vstack(&[top, b.clone()], Align::Left, 1 + b.baseline);
            Grid::hcat(&[
                Grid::column(&left, Class::Frame, 1 + b.baseline),
                Grid::column(&bar, Class::Frame, 1 + b.baseline),
                body_col,
            ])
        };
        match prefix {
            Some(p) => Grid::hcat(&[p, rad]),
            None => rad,
        }
    }

    fn scripts(&self, base: &Node, sub: Option<&Node>, sup: Option<&Node>) -> Grid {
        let b = self.node(base);
        let sub_g = sub.map(|s| self.script(s));
        let sup_g = sup.map(|s| self.script(s));
        let limits = matches!(
            base,
            Node::BigOp { limits: true, .. } | Node::Func { limits: true, .. }
        );
        if self.mode == Mode::Display && limits {
            let mut parts = Vec::new();
            if let Some(s) = &sup_g {
                parts.push(s.clone());
            }
            let base_row = parts.iter().map(|g: &Grid| g.height()).sum::<usize>() + b.baseline;
            parts.push(b.clone());
            if let Some(s) = &sub_g {
                parts.push(s.clone());
            }
            return Grid::vstack(&parts, Align::Center, base_row);
        }
        // Unicode sub/superscript characters keep simple scripts on one line.
        let sub_u = sub_g.as_ref().map(|g| g.to_script_chars(subscript_char));
        let sup_u = sup_g.as_ref().map(|g| g.to_script_chars(superscript_char));
        let all_unicode = sub_u.as_ref().is_none_or(|s| s.is_some())
            && sup_u.as_ref().is_none_or(|s| s.is_some());
        // A superscript wider than one column stays on its letter's line too
        // (`A^(π_θₖ)(s, a)`): raised a row above, it floats off the letter and leaves a gap as
        // wide as itself between the letter and what follows (`A    (s, a)`). A one-column
        // one sits at the letter's corner (`V^π` as ` π` over `V (s)`).
        let one_row_sup = sup_g
            .as_ref()
            .is_some_and(|g| g.height() == 1 && g.width > 1);
        if self.mode == Mode::Inline || (b.height() == 1 && (all_unicode || one_row_sup)) {
            let mut parts = vec![b];
            for (g, map, mark) in [
                (sub_g, subscript_char as fn(char) -> Option<char>, "_"),
                (sup_g, superscript_char, "^"),
            ] {
                if let Some(g) = g {
                    parts.extend(one_line_script(g, map, mark));
                }
            }
            return Grid::hcat(&parts);
        }
        // Two-dimensional: superscript up and to the right, subscript down and to the right.
        let sup_g = sup_g.unwrap_or_else(|| Grid::blank(0, 0, 0));
        let sub_g = sub_g.unwrap_or_else(|| Grid::blank(0, 0, 0));
        let sup_h = if sup.is_some() { sup_g.height() } else { 0 };
        let sub_h = if sub.is_some() { sub_g.height() } else { 0 };
        let w = b.width + sup_g.width.max(sub_g.width);
        let h = sup_h + b.height() + sub_h;
        let mut out = Grid::blank(w, h, sup_h + b.baseline);
        out.blit(&b, sup_h, 0);
        if sup.is_some() {
            out.blit(&sup_g, 0, b.width);
        }
        if sub.is_some() {
            out.blit(&sub_g, sup_h + b.height(), b.width);
        }
        out
    }

    fn under_over(&self, base: &Node, under: Option<&Node>, over: Option<&Node>) -> Grid {
        let b = self.node(base);
        let t = self.tight();
        if self.mode == Mode::Inline {
            let mut parts = vec![b];
            for (n, mark, map) in [
                (under, "_", subscript_char as fn(char) -> Option<char>),
                (over, "^", superscript_char),
            ] {
                if let Some(n) = n {
                    parts.extend(one_line_script(t.node(n), map, mark));
                }
            }
            return Grid::hcat(&parts);
        }
        let mut parts = Vec::new();
        let mut base_row = b.baseline;
        if let Some(o) = over {
            let g = self.script(o);
            base_row += g.height();
            parts.push(g);
        }
        parts.push(b);
        if let Some(u) = under {
            parts.push(self.script(u));
        }
        Grid::vstack(&parts, Align::Center, base_row)
    }

    fn accent(&self, accent: Accent, body: &Node) -> Grid {
        let b = self.node(body);
        let mark = match accent {
            Accent::Hat => '\u{0302}',
            Accent::Bar => '\u{0304}',
            Accent::Tilde => '\u{0303}',
            Accent::Overline => '\u{0305}',
            Accent::Vec => '\u{20D7}',
            Accent::Dot => '\u{0307}',
        };
        let visible = b.rows[b.baseline]
            .iter()
            .filter(|c| !c.sym.trim().is_empty())
            .count();
        if b.height() == 1 && visible <= 1 {
            return b.with_combining(mark, false);
        }
        if self.mode == Mode::Inline || b.height() > 1 {
            let every = matches!(accent, Accent::Bar | Accent::Overline);
            return b.with_combining(mark, every);
        }
        // A wide single-line body: draw the accent on the line above.
        let line = match accent {
            Accent::Bar | Accent::Overline => "_".repeat(b.width),
            Accent::Hat => format!("{:^w$}", "^", w = b.width),
            Accent::Tilde => format!("{:^w$}", "~", w = b.width),
            Accent::Vec => format!("{:>w$}", "→", w = b.width),
            Accent::Dot => format!("{:^w$}", "·", w = b.width),
        };
        let top = Grid::text(&line, Class::Frame);
        Grid::vstack(&[top, b], Align::Left, 1)
    }

    fn env(&self, kind: EnvKind, rows: &[Vec<Node>]) -> Grid {
        if self.mode == Mode::Inline {
            let mut parts = Vec::new();
            let (open, close) = match kind {
                EnvKind::BMatrix => ("[", "]"),
                EnvKind::PMatrix => ("(", ")"),
                EnvKind::Cases => ("{ ", ""),
                EnvKind::Aligned => ("", ""),
            };
            parts.push(Grid::text(open, Class::Frame));
            for (i, row) in rows.iter().enumerate() {
                if i > 0 {
                    parts.push(Grid::text("; ", Class::Ord));
                }
                for (j, cell) in row.iter().enumerate() {
                    if j > 0 && kind != EnvKind::Aligned {
                        parts.push(Grid::text(" ", Class::Blank));
                    }
                    let prev = (j > 0 && kind == EnvKind::Aligned).then_some(Kind::Ord);
                    parts.push(self.cell(cell, prev));
                }
            }
            parts.push(Grid::text(close, Class::Frame));
            return Grid::hcat(&parts);
        }
        let ncols = rows.iter().map(|r| r.len()).max().unwrap_or(0);
        // Lay out every cell; in aligned, cells after the first continue the row (so a leading
        // `=` is spaced as if the left-hand side were next to it).
        let grids: Vec<Vec<Grid>> = rows
            .iter()
            .map(|row| {
                row.iter()
                    .enumerate()
                    .map(|(j, cell)| {
                        let prev = (j > 0 && kind == EnvKind::Aligned).then_some(Kind::Ord);
                        self.cell(cell, prev)
                    })
                    .collect()
            })
            .collect();
        let mut col_w = vec![0usize; ncols];
        for row in &grids {
            for (j, g) in row.iter().enumerate() {
                col_w[j] = col_w[j].max(g.width);
            }
        }
        let align_of = |j: usize| match kind {
            EnvKind::Aligned if j.is_multiple_of(2) => Align::Right,
            EnvKind::Aligned | EnvKind::Cases => Align::Left,
            EnvKind::BMatrix | EnvKind::PMatrix => Align::Center,
        };
        let sep_before = |j: usize| match kind {
            EnvKind::Aligned => {
                if j > 0 && j.is_multiple_of(2) {
                    3
                } else {
                    0
                }
            }
            _ => {
                if j > 0 {
                    2
                } else {
                    0
                }
            }
        };
        let tall = grids.iter().flatten().any(|g| g.height() > 1);
        let mut lines = Vec::new();
        for (i, row) in grids.iter().enumerate() {
            if i > 0 && tall && kind == EnvKind::Aligned {
                lines.push(Grid::blank(0, 1, 0));
            }
            let mut parts = Vec::new();
            for (j, w) in col_w.iter().enumerate() {
                let sep = sep_before(j);
                if sep > 0 {
                    parts.push(Grid::blank(sep, 1, 0));
                }
                let g = row.get(j).cloned().unwrap_or_else(Grid::empty);
                parts.push(g.pad_to(*w, align_of(j)));
            }
            lines.push(Grid::hcat(&parts));
        }
        let height: usize = lines.iter().map(|g| g.height()).sum();
        let body = Grid::vstack(&lines, Align::Left, height.saturating_sub(1) / 2);
        match kind {
            EnvKind::Aligned => body,
            EnvKind::Cases => Grid::hcat(&[delimiter_grid("{", &body), Grid::blank(1, 1, 0), body]),
            EnvKind::BMatrix | EnvKind::PMatrix => {
                let (l, r) = if kind == EnvKind::BMatrix {
                    ("[", "]")
                } else {
                    ("(", ")")
                };
                let padded = Grid::hcat(&[Grid::blank(1, 1, 0), body, Grid::blank(1, 1, 0)]);
                Grid::hcat(&[
                    delimiter_grid(l, &padded),
                    padded.clone(),
                    delimiter_grid(r, &padded),
                ])
            }
        }
    }

    fn cell(&self, cell: &Node, prev: Option<Kind>) -> Grid {
        match cell {
            Node::Row(items) => self.row(items, prev),
            other => self.node(other),
        }
    }
}

/// Whether `node` laid out as `g` has a subscript set on a row below its base.
fn lowered_sub(node: &Node, g: &Grid) -> bool {
    matches!(node, Node::Scripts { sub: Some(_), .. }) && g.height() > g.baseline + 1
}

/// A script on the same line as its base. Unicode sub/superscript characters when every
/// character has one (`sₜ₊₁`, `xⁿ`); otherwise the script after a `_` or `^` mark, bare when it
/// is one symbol or one word (`π_θ`, `π_θₖ`, `a_Low`), in brackets when it is longer
/// (`s_(T+1)`, `A^(π_θₖ)`, `μ_(θ_targ)`), so that it is clear where the script ends. `map` is
/// [`subscript_char`] or [`superscript_char`], `mark` is `_` or `^`.
fn one_line_script(g: Grid, map: fn(char) -> Option<char>, mark: &str) -> Vec<Grid> {
    if let Some(s) = g.to_script_chars(map) {
        return vec![Grid::text(&s, Class::Ord)];
    }
    let flat = g.flat();
    if g.width == 1 || g.is_word() || wrapped_in_brackets(&flat) {
        return vec![Grid::text(mark, Class::Frame), g];
    }
    vec![
        Grid::text(&format!("{mark}("), Class::Frame),
        g,
        Grid::text(")", Class::Frame),
    ]
}

/// Whether `s` is one bracketed group, `(...)`: its first `(` closes at its last character.
fn wrapped_in_brackets(s: &str) -> bool {
    if !(s.starts_with('(') && s.ends_with(')')) {
        return false;
    }
    let mut depth = 0usize;
    let last = s.chars().count() - 1;
    for (i, c) in s.chars().enumerate() {
        match c {
            '(' => depth += 1,
            ')' => {
                depth = depth.saturating_sub(1);
                if depth == 0 {
                    return i == last;
                }
            }
            _ => {}
        }
    }
    false
}

/// Whether a linear fraction's part needs brackets (`(a+b)/2`, but `1/N`).
fn needs_parens(n: &Node) -> bool {
    match n {
        Node::Row(items) => items.iter().any(|i| {
            matches!(
                i,
                Node::Bin(_) | Node::Rel(_) | Node::Punct(_) | Node::Space(_) | Node::Frac(..)
            ) || matches!(i, Node::Func { .. } | Node::BigOp { .. })
        }),
        Node::Frac(..) | Node::Env { .. } | Node::Stack(_) => true,
        _ => false,
    }
}

/// A bracket as tall as `inner`, centred on its rows.
fn delimiter_grid(d: &str, inner: &Grid) -> Grid {
    let h = inner.height();
    if d.is_empty() {
        return Grid::blank(0, h, inner.baseline);
    }
    if h == 1 {
        let mut g = Grid::text(d, Class::Frame);
        g.baseline = 0;
        return g;
    }
    let piece = |top: &str, mid: &str, bottom: &str| -> Vec<String> {
        (0..h)
            .map(|i| {
                if i == 0 {
                    top
                } else if i + 1 == h {
                    bottom
                } else {
                    mid
                }
                .to_string()
            })
            .collect()
    };
    let brace = |top: &str, ext: &str, mid: &str, bottom: &str| -> Vec<String> {
        let centre = (h - 1) / 2;
        (0..h)
            .map(|i| {
                if i == 0 {
                    top
                } else if i + 1 == h {
                    bottom
                } else if i == centre && h >= 3 {
                    mid
                } else {
                    ext
                }
                .to_string()
            })
            .collect()
    };
    let angle = |first: &str, centre: &str, second: &str| -> Vec<String> {
        (0..h)
            .map(|i| {
                if h % 2 == 1 && i == h / 2 {
                    centre
                } else if i < h / 2 {
                    first
                } else {
                    second
                }
                .to_string()
            })
            .collect()
    };
    let chars = match d {
        "(" => piece("⎛", "⎜", "⎝"),
        ")" => piece("⎞", "⎟", "⎠"),
        "[" => piece("⎡", "⎢", "⎣"),
        "]" => piece("⎤", "⎥", "⎦"),
        "⌈" => piece("⎡", "⎢", "⎢"),
        "⌉" => piece("⎤", "⎥", "⎥"),
        "⌊" => piece("⎢", "⎢", "⎣"),
        "⌋" => piece("⎥", "⎥", "⎦"),
        "{" => brace("⎧", "⎪", "⎨", "⎩"),
        "}" => brace("⎫", "⎪", "⎬", "⎭"),
        "⟨" => angle("╱", "⟨", "╲"),
        "⟩" => angle("╲", "⟩", "╱"),
        "|" => piece("│", "│", "│"),
        "‖" => piece("‖", "‖", "‖"),
        other => (0..h)
            .map(|i| {
                if i == inner.baseline {
                    other.to_string()
                } else {
                    " ".to_string()
                }
            })
            .collect(),
    };
    Grid::column(&chars, Class::Frame, inner.baseline)
}

// ---------------------------------------------------------------------------------------------
// Public entry points
// ---------------------------------------------------------------------------------------------

/// Lay out a formula for use inside a line of text: always one row.
pub fn layout_inline(src: &str) -> Result<Grid, MathError> {
    let node = parse(src)?;
    let l = Layout {
        mode: Mode::Inline,
        tight: false,
    };
    Ok(l.node(&node))
}

/// Lay out a display formula in two dimensions, at most `max_width` columns wide where that
/// can be done:
/// - a row is broken before relations and operators, or after commas, onto several lines, each
///   continuation indented by two columns;
/// - a `\left( ... \right)` group still too wide is broken inside, the same way;
/// - the right-hand sides of an aligned environment are broken past the alignment column;
/// - whatever is still too wide is cut into pieces that fit, each piece after the first
///   starting with `↪`, so no character is lost ([`fit_by_cutting`]).
pub fn layout_display(src: &str, max_width: usize) -> Result<Grid, MathError> {
    let node = parse(src)?;
    let l = Layout {
        mode: Mode::Display,
        tight: false,
    };
    let full = l.node(&node);
    if full.width <= max_width {
        return Ok(full);
    }
    let lines = match &node {
        Node::Env {
            kind: EnvKind::Aligned,
            rows,
        } => l.aligned_broken(rows, max_width),
        Node::Row(items) => match items.as_slice() {
            [Node::Env {
                kind: EnvKind::Aligned,
                rows,
            }] => l.aligned_broken(rows, max_width),
            _ => {
                let mut out = Lines::starting_at(0);
                l.fill(items, None, &mut out, max_width, 2);
                Some(out.into_lines())
            }
        },
        _ => None,
    };
    let baseline = if lines.is_some() { 0 } else { full.baseline };
    let lines: Vec<Grid> = lines
        .unwrap_or_else(|| vec![full])
        .into_iter()
        .map(|g| fit_by_cutting(g, max_width))
        .collect();
    Ok(Grid::vstack(&lines, Align::Left, baseline))
}

/// A piece of a row being broken into lines (see [`Layout::row_parts`]).
struct Part<'n> {
    grid: Grid,
    /// Whether a line may start with this piece.
    breakable: bool,
    /// The node the piece was laid out from; `None` for the spaces between nodes.
    node: Option<&'n Node>,
}

/// Lines of a display formula being filled from left to right.
struct Lines {
    lines: Vec<Vec<Grid>>,
    /// The column the next piece goes to.
    col: usize,
}

impl Lines {
    /// No lines yet; the first starts at column `col` (the columns before it are someone
    /// else's).
    fn starting_at(col: usize) -> Lines {
        Lines {
            lines: vec![Vec::new()],
            col,
        }
    }

    fn push(&mut self, g: Grid) {
        self.col += g.width;
        if let Some(line) = self.lines.last_mut() {
            line.push(g);
        }
    }

    /// End the line (dropping the spaces it ended with) and start one indented by `indent`.
    fn new_line(&mut self, indent: usize) {
        if let Some(line) = self.lines.last_mut() {
            while line
                .last()
                .is_some_and(|g| g.to_strings().iter().all(|s| s.is_empty()))
            {
                line.pop();
            }
        }
        self.lines.push(vec![Grid::blank(indent, 1, 0)]);
        self.col = indent;
    }

    fn into_lines(self) -> Vec<Grid> {
        self.lines.iter().map(|parts| Grid::hcat(parts)).collect()
    }
}

/// The last resort for a formula wider than `max_width`: cut it into vertical slices that
/// fit, stacked one below the other. Every slice after the first starts with `↪` on its
/// baseline, so the learner sees that the formula goes on rather than losing its end.
fn fit_by_cutting(grid: Grid, max_width: usize) -> Grid {
    const MARK: usize = 2;
    if grid.width <= max_width || max_width <= MARK + 2 {
        return grid;
    }
    let mut slices = Vec::new();
    let mut start = 0;
    while start < grid.width {
        let room = if start == 0 {
            max_width
        } else {
            max_width - MARK
        };
        let mut end = (start + room).min(grid.width);
        // Never cut a double-width character in two.
        while end > start + 1 && end < grid.width && grid.starts_inside_a_char(end) {
            end -= 1;
        }
        let piece = grid.columns(start, end);
        slices.push(if start == 0 {
            piece
        } else {
            let mark = Grid::text("↪ ", Class::Frame);
            Grid::hcat(&[mark, piece])
        });
        start = end;
    }
    Grid::vstack(&slices, Align::Left, grid.baseline)
}

/// An inline formula as a plain string.
pub fn render_inline(src: &str) -> Result<String, MathError> {
    Ok(layout_inline(src)?.flat())
}

/// A display formula as plain lines (no width limit).
pub fn render_display(src: &str) -> Result<Vec<String>, MathError> {
    Ok(layout_display(src, usize::MAX)?.to_strings())
}

/// Styles for the parts of a formula.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MathStyle {
    pub ord: Style,
    pub op: Style,
    pub func: Style,
    pub text: Style,
    pub frame: Style,
    pub bold: Style,
}

impl MathStyle {
    fn of(&self, class: Class) -> Style {
        match class {
            Class::Ord => self.ord,
            Class::Op => self.op,
            Class::Func => self.func,
            Class::Text => self.text,
            Class::Frame => self.frame,
            Class::Bold => self.bold,
            Class::Blank => self.ord,
        }
    }
}

/// One row of a grid as styled spans, neighbours of the same class merged, trailing blanks cut.
fn row_spans(row: &[Cell], style: &MathStyle) -> Vec<Span<'static>> {
    let end = row
        .iter()
        .rposition(|c| !c.sym.trim().is_empty())
        .map_or(0, |i| i + 1);
    let mut spans: Vec<Span<'static>> = Vec::new();
    let mut cur = String::new();
    let mut cur_style: Option<Style> = None;
    for cell in &row[..end] {
        let s = style.of(cell.class);
        if cur_style != Some(s) && !cur.is_empty() {
            spans.push(Span::styled(
                std::mem::take(&mut cur),
                cur_style.unwrap_or(s),
            ));
        }
        cur_style = Some(s);
        cur.push_str(&cell.sym);
    }
    if !cur.is_empty() {
        spans.push(Span::styled(cur, cur_style.unwrap_or_default()));
    }
    spans
}

impl Grid {
    /// The grid as styled ratatui lines.
    pub fn to_lines(&self, style: &MathStyle) -> Vec<Line<'static>> {
        self.rows
            .iter()
            .map(|row| Line::from(row_spans(row, style)))
            .collect()
    }

    /// The grid's (single) row as styled spans, for inline maths.
    pub fn to_spans(&self, style: &MathStyle) -> Vec<Span<'static>> {
        self.rows
            .first()
            .map(|r| row_spans(r, style))
            .unwrap_or_default()
    }
}

/// A display formula as styled lines, broken to fit `max_width` where possible.
pub fn display_lines(
    src: &str,
    max_width: usize,
    style: &MathStyle,
) -> Result<Vec<Line<'static>>, MathError> {
    Ok(layout_display(src, max_width)?.to_lines(style))
}

/// An inline formula as styled spans.
pub fn inline_spans(src: &str, style: &MathStyle) -> Result<Vec<Span<'static>>, MathError> {
    Ok(layout_inline(src)?.to_spans(style))
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn display(src: &str) -> Vec<String> {
        match render_display(src) {
            Ok(lines) => lines,
            Err(e) => panic!("{src}: {e}"),
        }
    }

    fn inline(src: &str) -> String {
        match render_inline(src) {
            Ok(s) => s,
            Err(e) => panic!("{src}: {e}"),
        }
    }

    fn show(lines: &[String]) -> String {
        lines.join("\n")
    }

    #[test]
    fn greek_and_symbols_inline() {
        assert_eq!(inline(r"\alpha + \beta \leq \gamma"), "α + β ≤ γ");
        assert_eq!(inline(r"\nabla_\theta J"), "∇_θ J");
        assert_eq!(inline(r"x \in \mathbb{R}^n"), "x ∈ ℝⁿ");
        assert_eq!(inline(r"a \sim \pi"), "a ∼ π");
        assert_eq!(inline(r"\mathcal{D}"), "𝒟");
    }

    #[test]
    fn unicode_scripts_inline() {
        assert_eq!(inline("s_t"), "sₜ");
        assert_eq!(inline("s_{t+1}"), "sₜ₊₁");
        assert_eq!(inline(r"\gamma^t"), "γᵗ");
        assert_eq!(inline("x_i^2"), "xᵢ²");
        assert_eq!(inline("V^*(s)"), "V*(s)");
        assert_eq!(inline(r"A^\top"), "Aᵀ");
    }

    #[test]
    fn fallback_scripts_inline() {
        assert_eq!(inline(r"\pi_\theta"), "π_θ");
        assert_eq!(inline(r"\pi_{\theta}"), "π_θ");
        assert_eq!(inline(r"Q_{\psi}(s,a)"), "Q_ψ(s, a)");
        assert_eq!(inline(r"Q_{\phi}"), "Qᵩ");
    }

    /// Scripts without Unicode forms never show LaTeX braces: one symbol or word goes bare after
    /// `_` / `^`, anything longer in brackets, nested scripts by the same rules.
    #[test]
    fn nested_and_long_scripts_inline() {
        // One symbol with a Unicode subscript of its own counts as one word.
        assert_eq!(inline(r"\pi_{\theta_k}"), "π_θₖ");
        assert_eq!(inline(r"s,a \sim \pi_{\theta_k}"), "s, a ∼ π_θₖ");
        assert_eq!(inline(r"Q_{\phi_1}"), "Q_ϕ₁");
        assert_eq!(inline(r"s_{T+1}"), "s_(T+1)");
        assert_eq!(inline(r"A^{\pi_{\theta_k}}"), "A^(π_θₖ)");
        assert_eq!(inline(r"A^{\pi_{\theta_k}}(s,a)"), "A^(π_θₖ)(s, a)");
        assert_eq!(inline(r"\mu_{\theta_{targ}}"), "μ_(θ_targ)");
        assert_eq!(
            inline(r"a_{Low} \leq a \leq a_{High}"),
            "a_Low ≤ a ≤ a_High"
        );
        assert_eq!(inline(r"\phi_{i,targ}"), "ϕ_(i,targ)");
        assert_eq!(inline(r"\phi_{\text{targ}}"), "ϕ_targ");
        // A bare script is kept apart from a letter after it.
        assert_eq!(inline(r"\nabla_{\theta} J(\pi_{\theta})"), "∇_θ J(π_θ)");
        assert_eq!(inline(r"\tau \sim \pi_{\theta}"), "τ ∼ π_θ");
        // A script that is already one bracketed group gets no second pair.
        assert_eq!(inline(r"x_{(T)}"), "x_(T)");
        assert_eq!(inline(r"x_{(T)+(k)}"), "x_((T)+(k))");
        // Scripts that have Unicode forms are unchanged.
        assert_eq!(inline(r"\theta_{k+1}"), "θₖ₊₁");
        assert_eq!(
            inline(r"\mathcal{D} = \{\tau_i\}_{i=1,\ldots,N}"),
            "𝒟 = {τᵢ : i = 1, …, N}"
        );
    }

    #[test]
    fn nested_scripts_in_display_maths() {
        // PPO: the advantage's superscript and the expectation's subscript.
        let got = show(&display(r"A^{\pi_{\theta_k}}(s,a)"));
        assert_eq!(got, "A^(π_θₖ)(s, a)");
        let got = show(&display(r"\underE{s,a \sim \pi_{\theta_k}}{L}"));
        assert!(got.contains("s,a∼π_θₖ"), "{got}");
        // TD3: the target policy and the min over two targets.
        let got = show(&display(r"\mu_{\theta_{targ}}(s')"));
        assert!(got.contains("θ_targ"), "{got}");
        let got = show(&display(r"\min_{i=1,2} Q_{\phi_{i,targ}}(s', a'(s'))"));
        assert!(got.contains("ϕ_(i,targ)"), "{got}");
        assert!(!got.contains(['{', '}']), "{got}");
    }

    /// Issue #15: adjacent lowered subscripts are kept apart.
    #[test]
    fn issue_15_equations() {
        let got = display(r"\nabla_\theta \mathbb{E}_{\tau\sim\pi_\theta}[R(\tau)]");
        assert!(!show(&got).contains("θτ"), "{}", show(&got));
        assert!(got.iter().any(|l| l.contains("θ  τ∼π_θ")), "{}", show(&got));
    }

    /// Issue #15: a superscript on a subscripted symbol sits on its letter, inline and in
    /// display maths, instead of a row above with a gap after the letter (`A    (s, a)`).
    #[test]
    fn issue_15_superscript_on_a_subscripted_symbol_sits_on_its_letter() {
        let src = r"A^{\pi_{\theta_k}}(s,a)";
        assert_eq!(inline(src), "A^(π_θₖ)(s, a)");
        assert_eq!(display(src), vec!["A^(π_θₖ)(s, a)".to_string()]);
        // In a longer display formula too, on the line of the fraction bar.
        let got =
            display(r"L = \frac{\pi_{\theta}(a|s)}{\pi_{\theta_k}(a|s)} A^{\pi_{\theta_k}}(s,a)");
        let bar = got
            .iter()
            .find(|l| l.contains('─'))
            .cloned()
            .unwrap_or_default();
        assert!(bar.ends_with("A^(π_θₖ)(s, a)"), "{}", show(&got));
        assert!(!show(&got).contains("A    ("), "{}", show(&got));
    }

    /// Issue #15: a subscript on a set's closing brace is not plain text after the brace.
    #[test]
    fn issue_15_set_subscripts() {
        let src = r"\mathcal{D} = \{\tau_i\}_{i=1,\ldots,N}";
        assert_eq!(inline(src), "𝒟 = {τᵢ : i = 1, …, N}");
        assert!(!inline(src).contains("}_"));
        // In display maths the subscript is set below the line, after the brace.
        assert_eq!(
            display(src),
            vec!["𝒟 = {τᵢ}".to_string(), "        i=1,…,N".to_string()]
        );
        // Nested braces and a Unicode-able subscript keep their forms.
        assert_eq!(inline(r"\{x_i\}_i"), "{xᵢ}ᵢ");
        assert_eq!(inline(r"\{\{a\}, b\}_{k \in K}"), "{{a}, b : k ∈ K}");
    }

    /// Issue #15: adjacent subscripts do not run together (`∇_θ 𝔼_{τ∼π_θ}` was `θτ∼π_θ`).
    #[test]
    fn issue_15_adjacent_subscripts_stay_apart() {
        let got = display(r"\nabla_{\theta} \mathbb{E}_{\tau \sim \pi_{\theta}}[R(\tau)]");
        assert_eq!(show(&got), "∇  𝔼     [R(τ)]\n θ  τ∼π_θ");
        assert_eq!(
            inline(r"\nabla_{\theta} \mathbb{E}_{\tau \sim \pi_{\theta}}[R(\tau)]"),
            "∇_θ 𝔼_(τ∼π_θ)[R(τ)]"
        );
    }

    /// Issue #15: quiz text gets the same inline maths as lessons (it showed `A-pi(s, a)`).
    #[test]
    fn issue_15_quiz_text_has_inline_maths() {
        let md = "```quiz\nq = 'Which is $A^{\\pi}(s,a)$?'\nchoices = ['$Q^{\\pi}(s,a) - V^{\\pi}(s)$', '$V^{\\pi_{\\theta_k}}(s)$']\nanswer = 0\nwhy = 'Because.'\n```\n";
        use crate::tui::markdown::{render, RenderOptions, NONE_REVEALED, NO_FIRST_ANSWERS};
        let theme = crate::tui::theme::Theme::plain();
        let answers = std::collections::HashMap::new();
        let r = render(
            md,
            &RenderOptions {
                width: 70,
                theme: &theme,
                answers: &answers,
                first_answers: &NO_FIRST_ANSWERS,
                revealed: &NONE_REVEALED,
            },
        );
        assert!(r.issues.is_empty(), "{:?}", r.issues);
        let lines: Vec<String> = (0..r.lines.len()).map(|i| r.line_text(i)).collect();
        let t = lines.join("\n");
        assert!(t.contains("Which is A^π(s, a)?"), "{t}");
        assert!(t.contains("Q^π(s, a) − V^π(s)"), "{t}");
        assert!(t.contains("V^(π_θₖ)(s)"), "{t}");
        assert!(
            !t.contains('$') && !t.contains('\\') && !t.contains("-pi"),
            "{t}"
        );
    }

    /// Every formula of every lesson: (file name, line, source, whether it is display maths).
    fn lesson_formulas() -> Vec<(String, usize, String, bool)> {
        let files = crate::lessons::markdown_files_for_tests();
        let mut out = Vec::new();
        for file in &files {
            let text =
                std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let name = file
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            for (line, src, is_display) in crate::lessons::scan_lesson(&text).math {
                out.push((name.clone(), line, src, is_display));
            }
        }
        out
    }

    /// Every formula of every lesson renders without LaTeX left over: no `{` `}` (except for
    /// the lesson's own `\{ \}` set brackets and `cases` braces) and no `\command`.
    #[test]
    fn lesson_maths_shows_no_latex() {
        let mut formulas = 0;
        let mut scripts = 0;
        let mut bad = Vec::new();
        for (name, line, src, is_display) in lesson_formulas() {
            formulas += 1;
            scripts += src.matches("_{").count() + src.matches("^{").count();
            let out = if is_display {
                render_display(&src).map(|lines| lines.join("\n"))
            } else {
                render_inline(&src)
            };
            let out = out.unwrap_or_else(|e| panic!("{name}:{line}: {e}"));
            // Braces the formula asks for, as `\{` `\}` or a `cases` brace (drawn as
            // `{` when it is one row high).
            let cases = src.matches(r"\begin{cases}").count();
            let open_ok = src.matches(r"\{").count() + src.matches(r"\lbrace").count() + cases;
            let close_ok = src.matches(r"\}").count() + src.matches(r"\rbrace").count();
            let opens = out.matches('{').count();
            let closes = out.matches('}').count();
            if opens > open_ok || closes > close_ok || out.contains('\\') {
                bad.push(format!("{name}:{line}: `{src}` gives\n{out}"));
            }
        }
        assert!(
            formulas > 100 && scripts > 100,
            "{formulas} formulas, {scripts} scripts"
        );
        assert!(bad.is_empty(), "{}", bad.join("\n\n"));
    }

    /// At the smallest terminal (80 columns) every display formula of every lesson fits the
    /// room the lesson pane gives it, so no character is cut off at the right edge.
    #[test]
    fn lesson_display_maths_fits_the_80_column_pane() {
        let width = crate::tui::markdown::display_math_width(crate::tui::lesson::text_width(
            crate::tui::MIN_WIDTH,
        ));
        let mut checked = 0;
        let mut too_wide = Vec::new();
        for (name, line, src, is_display) in lesson_formulas() {
            if !is_display {
                continue;
            }
            checked += 1;
            let grid = layout_display(&src, width).unwrap_or_else(|e| panic!("{name}:{line}: {e}"));
            let lines = grid.to_strings();
            let widest = lines
                .iter()
                .map(|l| unicode_width::UnicodeWidthStr::width(l.trim_end()))
                .max()
                .unwrap_or(0);
            if widest > width {
                too_wide.push(format!(
                    "{name}:{line}: {widest} > {width} columns\n{}",
                    lines.join("\n")
                ));
            }
        }
        assert!(checked > 50, "only {checked} display formulas");
        assert!(too_wide.is_empty(), "{}", too_wide.join("\n\n"));
    }

    #[test]
    fn inline_fraction_and_sign() {
        assert_eq!(inline(r"\frac{1}{N}"), "1/N");
        assert_eq!(inline(r"\frac{a+b}{2}"), "(a + b)/2");
        assert_eq!(inline(r"\frac{1}{P}\nabla P"), "(1/P)∇P");
        assert_eq!(
            inline(r"\frac{d}{dx} \log x = \frac{1}{x}"),
            "(d/dx) log x = 1/x"
        );
        assert_eq!(inline(r"-x + y"), "−x + y");
        assert_eq!(inline(r"f(-x)"), "f(−x)");
        assert_eq!(inline(r"\sqrt{2}"), "√2");
    }

    #[test]
    fn primes_and_functions() {
        assert_eq!(inline("s'"), "s′");
        assert_eq!(inline(r"\log \pi(a|s)"), "log π(a|s)");
        assert_eq!(inline(r"\exp(x)"), "exp(x)");
        assert_eq!(
            inline(r"\operatorname{clip}(r, 1-\epsilon, 1+\epsilon)"),
            "clip(r, 1 − ϵ, 1 + ϵ)"
        );
    }

    #[test]
    fn text_keeps_spaces() {
        assert_eq!(inline(r"x \text{ if } y"), "x if y");
        assert_eq!(inline(r"\text{a b}"), "a b");
    }

    #[test]
    fn fraction_of_two_terms() {
        let got = display(r"\frac{a+b}{c}");
        assert_eq!(show(&got), " a + b\n───────\n   c");
    }

    #[test]
    fn fraction_baseline_lines_up() {
        let got = display(r"x = \frac{1}{2}");
        assert_eq!(show(&got), "     1\nx = ───\n     2");
    }

    #[test]
    fn sum_with_limits() {
        let got = display(r"\sum_{t=0}^{T} r_t");
        assert_eq!(show(&got), " T\n ∑  rₜ\nt=0");
    }

    #[test]
    fn max_with_limit_below() {
        let got = display(r"\max_{\pi} J");
        assert_eq!(show(&got), "max J\n π");
    }

    #[test]
    fn two_dimensional_scripts() {
        let got = display(r"\pi_{\theta}");
        assert_eq!(show(&got), "π\n θ");
        let got = display(r"V^{\pi}(s)");
        assert_eq!(show(&got), " π\nV (s)");
    }

    #[test]
    fn under_e() {
        let got = display(r"\underE{\tau \sim \pi}{R(\tau)}");
        assert_eq!(show(&got), " 𝔼 [R(τ)]\nτ∼π");
    }

    #[test]
    fn under_e_stacked_subscript() {
        let got = display(r"\underE{a \sim \pi \\ s' \sim P}{r}");
        assert_eq!(show(&got), " 𝔼  [r]\na∼π\ns′∼P");
    }

    #[test]
    fn growing_brackets() {
        let got = display(r"\left( \frac{a}{b} \right)");
        assert_eq!(show(&got), "⎛ a ⎞\n⎜───⎟\n⎝ b ⎠");
    }

    #[test]
    fn left_dot_right_bar() {
        let got = display(r"\left. x \right|_{0}");
        assert_eq!(show(&got), "x|₀");
    }

    #[test]
    fn sqrt_forms() {
        assert_eq!(show(&display(r"\sqrt{x+1}")), " _____\n√x + 1");
        let tall = display(r"\sqrt{\frac{a}{b}}");
        assert_eq!(show(&tall), " ┌───\n │ a\n │───\n╲│ b");
    }

    #[test]
    fn ppo_clip_objective() {
        let src = r"L(s,a,\theta_k,\theta) = \min\left( \frac{\pi_{\theta}(a|s)}{\pi_{\theta_k}(a|s)} A^{\pi_{\theta_k}}(s,a), \; \operatorname{clip}\left(\frac{\pi_{\theta}(a|s)}{\pi_{\theta_k}(a|s)}, 1 - \epsilon, 1+\epsilon \right) A^{\pi_{\theta_k}}(s,a) \right)";
        let got = display(src);
        let text = show(&got);
        // A fraction bar, the clip, and brackets that grew to the fraction's height.
        assert!(text.contains("───"), "{text}");
        assert!(text.contains("clip"), "{text}");
        assert!(text.contains('⎛') && text.contains('⎠'), "{text}");
        assert!(text.contains("1 − ϵ, 1 + ϵ"), "{text}");
        // Every line is as tall as the tallest part: the numerator, bar and denominator rows.
        assert!(got.len() >= 5, "{text}");
        let bar_row = got.iter().position(|l| l.contains("───")).unwrap_or(0);
        assert!(got[bar_row].contains("L(s, a, θ"), "{text}");
        assert!(got[bar_row].contains("= min"), "{text}");
    }

    #[test]
    fn aligned_derivation_three_rows() {
        let src = r"\begin{aligned} a &= b + c \\ &= d \\ &\le e \end{aligned}";
        let got = display(src);
        assert_eq!(show(&got), "a = b + c\n  = d\n  ≤ e");
    }

    #[test]
    fn align_star_with_tall_rows_gets_blank_separators() {
        let src = r"\begin{align*} x &= \frac{1}{2} \\ y &= 3 \end{align*}";
        let got = display(src);
        assert_eq!(show(&got), "     1\nx = ───\n     2\n\ny = 3");
    }

    #[test]
    fn bmatrix_2x2() {
        let got = display(r"\begin{bmatrix} a & b \\ c & d \end{bmatrix}");
        assert_eq!(show(&got), "⎡ a  b ⎤\n⎣ c  d ⎦");
    }

    #[test]
    fn pmatrix_3x1() {
        let got = display(r"\begin{pmatrix} 1 \\ 22 \\ 3 \end{pmatrix}");
        assert_eq!(show(&got), "⎛ 1  ⎞\n⎜ 22 ⎟\n⎝ 3  ⎠");
    }

    #[test]
    fn cases() {
        let got = display(r"f(x) = \begin{cases} 1 & x > 0 \\ 0 & \text{otherwise} \end{cases}");
        assert_eq!(show(&got), "f(x) = ⎧ 1  x > 0\n       ⎩ 0  otherwise");
    }

    #[test]
    fn accents() {
        assert_eq!(inline(r"\hat{A}_t"), "A\u{302}ₜ");
        assert_eq!(inline(r"\bar{x}"), "x\u{304}");
        assert_eq!(show(&display(r"\overline{xy}")), "__\nxy");
        assert_eq!(inline(r"\overline{xy}"), "x\u{305}y\u{305}");
    }

    #[test]
    fn overset_and_underset() {
        assert_eq!(show(&display(r"\overset{a}{=}")), "a\n=");
        assert_eq!(
            show(&display(r"\underset{x}{\arg\max} f")),
            "arg max f\n   x"
        );
    }

    #[test]
    fn bold_and_blackboard() {
        assert_eq!(inline(r"\mathbf{x} \cdot \boldsymbol{\mu}"), "x · μ");
        assert_eq!(inline(r"\mathbb{E}[X]"), "𝔼[X]");
    }

    #[test]
    fn spacing_commands() {
        assert_eq!(inline(r"a\,b\quad c\qquad d\!e~f"), "a b  c    de f");
    }

    #[test]
    fn unknown_command_is_an_error_with_position() {
        let e = parse(r"x + \foo y").unwrap_err();
        assert_eq!(e.pos, 4);
        assert!(e.message.contains("\\foo"), "{}", e.message);
        let e = parse(r"\therefore x").unwrap_err();
        assert!(e.message.contains("\\therefore"));
    }

    #[test]
    fn structural_errors() {
        assert!(parse("{a").is_err());
        assert!(parse("a}").is_err());
        assert!(parse(r"\left( a").is_err());
        assert!(parse(r"a \right)").is_err());
        assert!(parse(r"\begin{aligned} a").is_err());
        assert!(parse(r"\begin{matrix} a \end{matrix}").is_err());
        assert!(parse(r"\begin{aligned} a \end{cases}").is_err());
        assert!(parse("a & b").is_err());
        assert!(parse("x_a_b").is_err());
        assert!(parse("a # b").is_err());
        assert!(parse(r"\frac{a}").is_err());
        assert!(parse("\\").is_err());
    }

    #[test]
    fn every_command_in_the_brief_parses() {
        let all = r"\alpha \beta \gamma \delta \epsilon \varepsilon \zeta \eta \theta \vartheta \iota
            \kappa \lambda \mu \nu \xi \pi \rho \sigma \tau \upsilon \phi \varphi \chi \psi \omega
            \Gamma \Delta \Theta \Lambda \Xi \Pi \Sigma \Phi \Psi \Omega
            \frac{a}{b} \dfrac{a}{b} \tfrac{a}{b} \sqrt{x} \sum_{i}^{n} \prod_{i} \int_0^1 \lim_{x \to 0}
            \log \exp \max \min \arg \sup \inf \det \Pr \operatorname{name} \text{words} \mathrm{x}
            \mathbf{x} \mathbb{E} \mathbb{R} \mathbb{N} \mathcal{X} \boldsymbol{x}
            \underE{s}{e} \underset{a}{b} \overset{a}{b} \hat{x} \bar{x} \tilde{x} \overline{x}
            \vec{x} \dot{x}
            \nabla \partial \infty \cdot \times \odot \otimes \pm \leq \geq \le \ge \neq \approx
            \propto \sim \doteq \equiv \to \rightarrow \leftarrow \Rightarrow \Leftarrow \gets
            \mapsto \mid \| \in \notin \subset \subseteq \cup \cap \forall \exists \ldots \cdots
            \dots \top \intercal \langle \rangle \ell \circ \star \prime \emptyset \land \lor \neg
            \lceil \rceil \lfloor \rfloor
            \left( a \right) \left[ a \right] \left\{ a \right\} \left| a \right| \left. a \right.
            \big( \Big) \{ \}
            \, \; \: \quad \qquad \! ~
            + - = < > / ( ) [ ] | , . ; : ! ' *";
        if let Err(e) = parse(all) {
            panic!("{e}");
        }
        for env in ["aligned", "align*", "cases", "bmatrix", "pmatrix"] {
            let src = format!(r"\begin{{{env}}} a & b \\ c & d \end{{{env}}}");
            if let Err(e) = render_display(&src) {
                panic!("{env}: {e}");
            }
            if let Err(e) = render_inline(&src) {
                panic!("{env}: {e}");
            }
        }
    }

    #[test]
    fn inline_is_always_one_line() {
        let g = layout_inline(
            r"\frac{\sum_{t=0}^T r_t}{\sqrt{\frac{a}{b}}} \begin{bmatrix} a \\ b \end{bmatrix}",
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(g.to_strings().len(), 1);
    }

    #[test]
    fn seed_style_value_function() {
        let got = display(r"V^{\pi}(s) = \underE{\tau \sim \pi}{R(\tau)\left| s_0 = s\right.}");
        assert_eq!(show(&got), " π\nV (s) =  𝔼 [R(τ)|s₀ = s]\n        τ∼π");
    }

    #[test]
    fn policy_gradient_aligned() {
        let src = r"\begin{align*}
            \nabla_{\theta} J(\pi_{\theta}) &= \nabla_{\theta} \underE{\tau \sim \pi_{\theta}}{R(\tau)} \\
            &= \underE{\tau \sim \pi_{\theta}}{\sum_{t=0}^{T} \nabla_{\theta} \log \pi_{\theta}(a_t |s_t) R(\tau)} & \text{grad-log-prob}
        \end{align*}";
        let got = display(src);
        let text = show(&got);
        assert!(text.contains('∑'));
        assert!(text.contains("grad-log-prob"));
        assert!(text.contains("log π"));
    }

    #[test]
    fn long_display_breaks_at_operators() {
        let src = r"a + b + c + d + e + f + g + h + i + j = k";
        let g = layout_display(src, 12).unwrap_or_else(|e| panic!("{e}"));
        let lines = g.to_strings();
        assert!(lines.len() > 1, "{lines:?}");
        assert!(lines.iter().all(|l| l.chars().count() <= 12), "{lines:?}");
        assert!(lines[1].starts_with("  +"), "{lines:?}");
    }

    fn widest(lines: &[String]) -> usize {
        lines
            .iter()
            .map(|l| unicode_width::UnicodeWidthStr::width(l.as_str()))
            .max()
            .unwrap_or(0)
    }

    const PPO_CLIP: &str = r"L(s,a,\theta_k,\theta) = \min\left( \frac{\pi_{\theta}(a|s)}{\pi_{\theta_k}(a|s)} A^{\pi_{\theta_k}}(s,a), \; \text{clip}\left( \frac{\pi_{\theta}(a|s)}{\pi_{\theta_k}(a|s)}, 1-\epsilon, 1+\epsilon \right) A^{\pi_{\theta_k}}(s,a) \right)";

    #[test]
    fn wide_bracket_group_breaks_inside_after_a_comma() {
        let g = layout_display(PPO_CLIP, 50).unwrap_or_else(|e| panic!("{e}"));
        let lines = g.to_strings();
        let text = show(&lines);
        assert!(widest(&lines) <= 50, "{text}");
        assert!(!text.contains('↪'), "nothing needs cutting:\n{text}");
        // The min's brackets open on one line and close on a later one; the break comes
        // after the comma between its two arguments, not inside `(s, a)`.
        let open = lines.iter().position(|l| l.contains("min⎜")).unwrap_or(99);
        let close = lines.iter().rposition(|l| l.ends_with('⎞')).unwrap_or(0);
        assert!(open < close, "{text}");
        assert!(lines[open].ends_with("(s, a),"), "{text}");
        assert!(text.contains("clip⎜"), "{text}");
    }

    #[test]
    fn aligned_rows_break_past_the_alignment_column() {
        let src = r"\begin{aligned} \nabla_{\theta} \log P(\tau | \theta) &= \nabla_{\theta} \log \rho_0 (s_0) + \sum_{t=0}^{T} \Big( \nabla_{\theta} \log P(s_{t+1}|s_t, a_t) + \nabla_{\theta} \log \pi_{\theta}(a_t |s_t)\Big) \\ &= 0 \end{aligned}";
        let full = display(src);
        assert!(widest(&full) > 60, "{}", show(&full));
        let g = layout_display(src, 60).unwrap_or_else(|e| panic!("{e}"));
        let lines = g.to_strings();
        let text = show(&lines);
        assert!(widest(&lines) <= 60, "{text}");
        assert!(!text.contains('↪'), "{text}");
        // The second term moved to a line of its own, indented past the `=`.
        let col = |l: &str, c: char| l.chars().position(|x| x == c);
        let eq = lines.iter().find_map(|l| col(l, '=')).unwrap_or(0);
        let cont = lines
            .iter()
            .find(|l| l.trim_start().starts_with("+ ∇"))
            .unwrap_or_else(|| panic!("{text}"));
        assert!(col(cont, '+').unwrap_or(0) > eq, "{text}");
        assert!(text.contains("P(sₜ₊₁|sₜ, aₜ)"), "{text}");
    }

    #[test]
    fn what_cannot_be_broken_is_cut_visibly() {
        let src = r"\text{abcdefghijklmnopqrstuvwxyz}";
        let g = layout_display(src, 10).unwrap_or_else(|e| panic!("{e}"));
        let lines = g.to_strings();
        assert!(widest(&lines) <= 10, "{lines:?}");
        assert!(lines.len() > 2, "{lines:?}");
        assert!(lines[1..].iter().all(|l| l.starts_with("↪ ")), "{lines:?}");
        let joined: String = lines.iter().map(|l| l.trim_start_matches("↪ ")).collect();
        assert_eq!(joined, "abcdefghijklmnopqrstuvwxyz");
    }

    /// Random token soup must give an error or a layout, never a panic.
    #[test]
    fn random_input_never_panics() {
        let pieces = [
            "x",
            "2",
            "+",
            "-",
            "=",
            "{",
            "}",
            "_",
            "^",
            "&",
            r"\\",
            r"\frac",
            r"\sqrt",
            "[",
            "]",
            "(",
            ")",
            "|",
            r"\left(",
            r"\right)",
            r"\left.",
            r"\right|",
            r"\sum",
            r"\int",
            r"\max",
            r"\underE",
            r"\underset",
            r"\hat",
            r"\overline",
            r"\text{a b}",
            r"\begin{aligned}",
            r"\end{aligned}",
            r"\begin{bmatrix}",
            r"\end{bmatrix}",
            r"\begin{cases}",
            r"\end{cases}",
            r"\alpha",
            r"\mathbb{R}",
            r"\mathcal{D}",
            "'",
            " ",
            r"\,",
            r"\quad",
            r"\{",
            r"\}",
            r"\sqrt[3]",
            r"\operatorname{clip}",
        ];
        let mut seed: u64 = 0x2545_F491_4F6C_DD1D;
        for _ in 0..3000 {
            let mut src = String::new();
            let n = (seed % 12) as usize + 1;
            for _ in 0..n {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                src.push_str(pieces[(seed % pieces.len() as u64) as usize]);
            }
            let _ = render_inline(&src);
            let _ = layout_display(&src, (seed % 30) as usize);
        }
    }

    #[test]
    fn styled_lines_match_plain_text() {
        let style = MathStyle {
            ord: Style::default(),
            op: Style::default(),
            func: Style::default(),
            text: Style::default(),
            frame: Style::default(),
            bold: Style::default(),
        };
        let src = r"\frac{a}{b} + \log x";
        let lines = display_lines(src, 80, &style).unwrap_or_else(|e| panic!("{e}"));
        let plain: Vec<String> = lines
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect();
        assert_eq!(plain, display(src));
    }
}
