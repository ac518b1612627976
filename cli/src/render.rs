//! Rendering diagnostics with file:line:col, source excerpts and carets.

use codespan_reporting::diagnostic::{Diagnostic as Report, Label as ReportLabel};
use codespan_reporting::files::SimpleFiles;
use codespan_reporting::term::{self, termcolor};

use ehac_dsl::{Diagnostic, Diagnostics, SourceMap};

fn files(sources: &SourceMap) -> SimpleFiles<String, &str> {
    let mut files = SimpleFiles::new();
    for (_, f) in sources.files() {
        files.add(f.name.display().to_string(), f.text.as_str());
    }
    files
}

fn report(d: &Diagnostic) -> Report<usize> {
    let mut labels = Vec::new();
    if let Some(p) = &d.primary {
        labels.push(
            ReportLabel::primary(p.span.file.0 as usize, p.span.start as usize..p.span.end as usize)
                .with_message(&p.message),
        );
    }
    for l in &d.secondary {
        labels.push(
            ReportLabel::secondary(l.span.file.0 as usize, l.span.start as usize..l.span.end as usize)
                .with_message(&l.message),
        );
    }
    let mut notes = d.notes.clone();
    if let Some(h) = &d.help {
        notes.push(format!("help: {h}"));
    }
    let report = match d.severity {
        ehac_dsl::Severity::Error => Report::error(),
        ehac_dsl::Severity::Warning => Report::warning(),
    };
    report
        .with_code(d.code)
        .with_message(&d.message)
        .with_labels(labels)
        .with_notes(notes)
}

/// Plain text, for tests and for non-terminal output.
pub fn to_string(diags: &Diagnostics, sources: &SourceMap) -> String {
    let files = files(sources);
    let mut out = termcolor::NoColor::new(Vec::new());
    let config = term::Config::default();
    for d in diags.iter() {
        let _ = term::emit(&mut out, &config, &files, &report(d));
    }
    String::from_utf8_lossy(&out.into_inner()).into_owned()
}

/// To stderr, colored when it is a terminal.
pub fn to_stderr(diags: &Diagnostics, sources: &SourceMap) {
    let files = files(sources);
    let choice = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        termcolor::ColorChoice::Auto
    } else {
        termcolor::ColorChoice::Never
    };
    let stream = termcolor::StandardStream::stderr(choice);
    let mut lock = stream.lock();
    let config = term::Config::default();
    for d in diags.iter() {
        let _ = term::emit(&mut lock, &config, &files, &report(d));
    }
}
