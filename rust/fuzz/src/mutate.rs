//! A small deterministic mutator: the same generator state and corpus give the same inputs.
//! One to four stacked edits per input, drawn from byte-level edits (bit flips, byte insert,
//! delete, duplication of a chunk, splice with another seed, truncation, interesting binary
//! values) and text-level ones (a number token replaced by an interesting number or a long digit
//! string, a dictionary word inserted, a line duplicated, dropped or swapped).

use flakelab_core::random::SplitMix64;

/// Numbers that parsers get wrong: overflow, underflow, NaN spellings, signed zero, integers past
/// 2⁵³/2⁶³/2⁶⁴, hex and underscores, and half-formed exponents.
pub const NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "+0",
    "1",
    "-1",
    "0.5",
    "90",
    "90.0000000001",
    "180",
    "360",
    "-360.0001",
    "1e308",
    "-1e308",
    "1e309",
    "1.7976931348623157e308",
    "4.9e-324",
    "2.2250738585072014e-308",
    "1e-400",
    "NaN",
    "nan",
    "-NaN",
    "inf",
    "-inf",
    "Infinity",
    "-infinity",
    "9007199254740993",
    "9223372036854775807",
    "9223372036854775808",
    "-9223372036854775809",
    "18446744073709551616",
    "340282366920938463463374607431768211456",
    "4294967296",
    "2147483648",
    "-2147483649",
    "0x10",
    "1_000",
    ".5",
    "5.",
    "e5",
    "1e",
    "1e+",
    "--1",
    "1.2.3",
    "١",
    "1e-7",
    "0.000000000000000000000000000000000000000000000001",
];

/// Binary values for 4- and 8-byte fields (little-endian): extreme integers, the MERL dimensions,
/// and the f64 specials.
fn binary_value(rng: &mut SplitMix64) -> Vec<u8> {
    let k = rng.next_u64() % 20;
    match k {
        0 => 0i32.to_le_bytes().to_vec(),
        1 => (-1i32).to_le_bytes().to_vec(),
        2 => i32::MAX.to_le_bytes().to_vec(),
        3 => i32::MIN.to_le_bytes().to_vec(),
        4 => 90i32.to_le_bytes().to_vec(),
        5 => 180i32.to_le_bytes().to_vec(),
        6 => 100_000i32.to_le_bytes().to_vec(),
        7 => (1i32 << 24).to_le_bytes().to_vec(),
        8 => 65_535i32.to_le_bytes().to_vec(),
        9 => f64::NAN.to_le_bytes().to_vec(),
        10 => f64::INFINITY.to_le_bytes().to_vec(),
        11 => f64::NEG_INFINITY.to_le_bytes().to_vec(),
        12 => (-0.0f64).to_le_bytes().to_vec(),
        13 => f64::MAX.to_le_bytes().to_vec(),
        14 => f64::MIN_POSITIVE.to_le_bytes().to_vec(),
        15 => 5e-324f64.to_le_bytes().to_vec(),
        16 => (-1.0f64).to_le_bytes().to_vec(),
        17 => u64::MAX.to_le_bytes().to_vec(),
        18 => f32::NAN.to_le_bytes().to_vec(),
        _ => f32::INFINITY.to_le_bytes().to_vec(),
    }
}

pub struct Mutator {
    pub rng: SplitMix64,
    /// The longest input made (a long digit string may pass it once, up to [`GIANT`]).
    pub max_len: usize,
    /// Target-specific words (column names, JSON keys, attribute names).
    pub dict: &'static [&'static str],
}

/// The longest input a giant digit string makes (ten million digits: the case).
pub const GIANT: usize = 10_000_000;

impl Mutator {
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.rng.next_u64() % n as u64) as usize
        }
    }

    fn chance(&mut self, one_in: u64) -> bool {
        self.rng.next_u64().is_multiple_of(one_in)
    }

    /// A new input from `base`, with `other` (another corpus entry) available for a splice.
    pub fn mutate(&mut self, base: &[u8], other: &[u8]) -> Vec<u8> {
        let mut v = base.to_vec();
        let edits = 1 + self.below(4);
        for _ in 0..edits {
            self.edit(&mut v, other);
        }
        v.truncate(GIANT + self.max_len);
        v
    }

    fn edit(&mut self, v: &mut Vec<u8>, other: &[u8]) {
        let n = v.len();
        match self.below(16) {
            0 | 1 => {
                if n > 0 {
                    let i = self.below(n);
                    v[i] ^= 1 << self.below(8);
                }
            }
            2 => {
                if n > 0 {
                    let i = self.below(n);
                    v[i] = self.rng.next_u64() as u8;
                }
            }
            3 => {
                if n < self.max_len {
                    let i = self.below(n + 1);
                    let b = match self.below(4) {
                        0 => b',',
                        1 => b'\n',
                        2 => self.rng.next_u64() as u8,
                        _ => *v.get(self.below(n.max(1))).unwrap_or(&b'0'),
                    };
                    v.insert(i, b);
                }
            }
            4 => {
                if n > 0 {
                    let i = self.below(n);
                    let len = 1 + self.below((n - i).min(64));
                    v.drain(i..i + len);
                }
            }
            5 => {
                // Duplicate a chunk (rows, attributes, array elements).
                if n > 0 {
                    let i = self.below(n);
                    let len = 1 + self.below((n - i).min(512));
                    let times = if self.chance(8) { 1 + self.below(64) } else { 1 };
                    if n + len * times <= self.max_len {
                        let chunk = v[i..i + len].to_vec();
                        let at = self.below(n + 1);
                        let ins: Vec<u8> = chunk.iter().copied().cycle().take(len * times).collect();
                        v.splice(at..at, ins);
                    }
                }
            }
            6 => {
                // Splice: a prefix of this input and a suffix of the other.
                if !other.is_empty() {
                    let i = self.below(n + 1);
                    let j = self.below(other.len());
                    v.truncate(i);
                    v.extend_from_slice(&other[j..]);
                    v.truncate(self.max_len.max(i));
                }
            }
            7 => {
                if n > 0 {
                    let keep = self.below(n);
                    v.truncate(keep);
                }
            }
            8 => {
                let word = binary_value(&mut self.rng);
                if n >= word.len() {
                    // Aligned half the time (the fields of binary formats are).
                    let mut i = self.below(n - word.len() + 1);
                    if self.chance(2) {
                        i -= i % word.len();
                    }
                    v[i..i + word.len()].copy_from_slice(&word);
                }
            }
            9 | 10 => {
                let num = NUMBERS[self.below(NUMBERS.len())].as_bytes().to_vec();
                self.replace_number(v, num);
            }
            11 => {
                // A long digit string: a hundred to a hundred thousand digits (log-uniform), rarely ten million.
                let len = if self.chance(2000) { GIANT } else { 10f64.powf(2.0 + 3.0 * self.rng.uniform()) as usize };
                let digit = b'1' + self.below(9) as u8;
                let mut num = vec![digit; len];
                if self.chance(3) {
                    num.insert(1, b'.');
                }
                self.replace_number(v, num);
            }
            12 => {
                if !self.dict.is_empty() && n < self.max_len {
                    let w = self.dict[self.below(self.dict.len())].as_bytes();
                    let i = self.below(n + 1);
                    v.splice(i..i, w.iter().copied());
                }
            }
            13 => self.line_edit(v),
            14 => {
                // Small arithmetic on a byte or a little-endian u32.
                if n >= 4 && self.chance(2) {
                    let i = self.below(n - 3);
                    let x = u32::from_le_bytes([v[i], v[i + 1], v[i + 2], v[i + 3]]);
                    let d = 1 + self.below(32) as u32;
                    let y = if self.chance(2) { x.wrapping_add(d) } else { x.wrapping_sub(d) };
                    v[i..i + 4].copy_from_slice(&y.to_le_bytes());
                } else if n > 0 {
                    let i = self.below(n);
                    let d = 1 + self.below(16) as u8;
                    v[i] = if self.chance(2) { v[i].wrapping_add(d) } else { v[i].wrapping_sub(d) };
                }
            }
            _ => {
                // Overwrite a run with bytes copied from elsewhere in the input.
                if n > 1 {
                    let from = self.below(n);
                    let to = self.below(n);
                    let len = 1 + self.below((n - from.max(to)).min(32));
                    let chunk = v[from..from + len].to_vec();
                    v[to..to + len].copy_from_slice(&chunk);
                }
            }
        }
    }

    /// Replaces a number-looking token (a run of digits, signs, dots, `e`) with `num`, or inserts
    /// `num` at a random place when the input has none.
    fn replace_number(&mut self, v: &mut Vec<u8>, num: Vec<u8>) {
        let n = v.len();
        let is_num = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'+' || b == b'e' || b == b'E';
        let start = self.below(n + 1);
        let found = (start..n).chain(0..start).find(|&i| v[i].is_ascii_digit());
        match found {
            Some(i) => {
                let mut a = i;
                while a > 0 && is_num(v[a - 1]) {
                    a -= 1;
                }
                let mut b = i;
                while b < n && is_num(v[b]) {
                    b += 1;
                }
                v.splice(a..b, num);
            }
            None => {
                v.splice(start..start, num);
            }
        }
    }

    fn line_edit(&mut self, v: &mut Vec<u8>) {
        let mut lines: Vec<Vec<u8>> = v.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
        let n = lines.len();
        if n == 0 {
            return;
        }
        let i = self.below(n);
        match self.below(4) {
            0 => {
                if v.len() + lines[i].len() < self.max_len {
                    let l = lines[i].clone();
                    let times = if self.chance(4) { 1 + self.below(200) } else { 1 };
                    for _ in 0..times {
                        lines.insert(i, l.clone());
                    }
                }
            }
            1 => {
                lines.remove(i);
            }
            2 => {
                let j = self.below(n);
                lines.swap(i, j);
            }
            _ => {
                // A field of a CSV line duplicated or dropped.
                let mut fields: Vec<Vec<u8>> = lines[i].split(|&b| b == b',').map(<[u8]>::to_vec).collect();
                let k = self.below(fields.len());
                if self.chance(2) {
                    let f = fields[k].clone();
                    fields.insert(k, f);
                } else if fields.len() > 1 {
                    fields.remove(k);
                }
                lines[i] = fields.join(&b","[..]);
            }
        }
        *v = lines.join(&b"\n"[..]);
    }
}
