//! The parser never panics: every prefix of valid files, random garbage, random
//! token soup and pathological nesting all give `Ok` or diagnostics with sane spans.

use ehac_dsl::{parse_file, FileId};

/// Parses and checks that every span lies inside the text, on char boundaries.
fn check(src: &str) {
    if let Err(diags) = parse_file(FileId(0), src) {
        assert!(!diags.is_empty());
        for d in diags.iter() {
            assert!(d.code.starts_with("E01"), "{}", d.code);
            let span = d.primary.as_ref().expect("syntax errors have a location").span;
            assert!(
                span.start <= span.end && span.end as usize <= src.len(),
                "{d:?} in {src:?}"
            );
            assert!(src.is_char_boundary(span.start as usize) && src.is_char_boundary(span.end as usize));
        }
    }
}

const VALID: [&str; 4] = [
    include_str!("data/reference.eham"),
    include_str!("data/bouncing.eham"),
    include_str!("data/functions.eham"),
    include_str!("data/packages.eham"),
];

#[test]
fn every_prefix_of_valid_files() {
    for src in VALID {
        for (i, _) in src.char_indices() {
            check(&src[..i]);
        }
    }
}

#[test]
fn every_suffix_of_valid_files() {
    for src in VALID {
        for (i, _) in src.char_indices().step_by(3) {
            check(&src[i..]);
        }
    }
}

/// A tiny deterministic generator, so failures reproduce without a dependency.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self, n: usize) -> usize {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n
    }
}

#[test]
fn random_bytes() {
    let alphabet: Vec<char> = "ab1.eE+-*/^()[],:=<>\"\\ \t\n\r/µΩé_x#%".chars().collect();
    let mut rng = Lcg(1);
    for _ in 0..2000 {
        let len = rng.next(60);
        let src: String = (0..len).map(|_| alphabet[rng.next(alphabet.len())]).collect();
        check(&src);
    }
}

#[test]
fn random_token_soup() {
    let tokens = [
        "component",
        "model",
        "domain",
        "end",
        "equations",
        "initial",
        "connections",
        "experiment",
        "parameter",
        "structural",
        "variable",
        "discrete",
        "node",
        "input",
        "output",
        "extends",
        "across",
        "through",
        "when",
        "elsewhen",
        "then",
        "if",
        "elseif",
        "else",
        "reinit",
        "connect",
        "and",
        "or",
        "not",
        "true",
        "false",
        "x",
        "y.z",
        "1",
        "2.5",
        "kg*mm^2",
        "1/s",
        "kgg",
        "m^99999",
        "=",
        "==",
        "<",
        "+",
        "-",
        "*",
        "/",
        "^",
        "(",
        ")",
        ",",
        ":",
        "[",
        "]",
        "\"d\"",
        "\n",
        "\n",
        "\n",
        " ",
        "//c\n",
        "/*c*/",
    ];
    let mut rng = Lcg(42);
    for _ in 0..3000 {
        let len = rng.next(40);
        let mut src = String::from("component C\n");
        for _ in 0..len {
            src.push_str(tokens[rng.next(tokens.len())]);
            src.push(' ');
        }
        check(&src);
        src.push_str("\nend\n");
        check(&src);
    }
}

#[test]
fn mutations_of_valid_files() {
    let mut rng = Lcg(7);
    for src in VALID {
        let chars: Vec<char> = src.chars().collect();
        for _ in 0..500 {
            let mut c = chars.clone();
            let i = rng.next(c.len());
            match rng.next(3) {
                0 => {
                    c.remove(i);
                }
                1 => c.insert(i, ['(', ')', '\n', '"', '-', 'x', '1'][rng.next(7)]),
                _ => {
                    let j = rng.next(c.len());
                    c.swap(i, j);
                }
            }
            check(&c.into_iter().collect::<String>());
        }
    }
}

/// Parses on a thread with a small stack (like a test harness or a compiler thread);
/// the input must be rejected as too deeply nested.
fn on_small_stack(src: String) {
    let worker = std::thread::Builder::new().stack_size(2 << 20).spawn(move || {
        check(&src);
        parse_file(FileId(0), &src).err().map(|d| d.0[0].message.clone())
    });
    let message = worker.expect("spawn").join().expect("no panic, no stack overflow");
    let message = message.expect("deep nesting is an error");
    assert!(message.contains("nested"), "{message}");
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    for depth in [300, 5_000, 100_000] {
        let open = "(".repeat(depth);
        let close = ")".repeat(depth);
        on_small_stack(format!("component C\nequations\n  x = {open}1{close}\nend\n"));
        on_small_stack(format!("component C\nequations\n  x = {}1\nend\n", "-".repeat(depth)));
        on_small_stack(format!(
            "component C\nequations\n  x = {}1\nend\n",
            "not ".repeat(depth)
        ));
        on_small_stack(format!("component C\nequations\n  x = 1{}\nend\n", "^1".repeat(depth)));
        on_small_stack(format!(
            "component C\nequations\n  x = 1{}\nend\n",
            " + 1".repeat(depth)
        ));
        on_small_stack(format!(
            "component C\nequations\n  x = {}1{close}\nend\n",
            "f(".repeat(depth)
        ));
        let n = depth.min(5_000);
        let whens = format!("{}{}", "when c then\n".repeat(n), "end\n".repeat(n));
        on_small_stack(format!("component C\nequations\n{whens}end\n"));
    }
}

#[test]
fn moderate_nesting_is_fine() {
    let src = format!(
        "component C\nequations\n  x = {}1{}\nend\n",
        "(".repeat(100),
        ")".repeat(100)
    );
    assert!(parse_file(FileId(0), &src).is_ok());
    let src = format!("component C\nequations\n  x = 1{}\nend\n", " + 1".repeat(200));
    assert!(parse_file(FileId(0), &src).is_ok());
}
