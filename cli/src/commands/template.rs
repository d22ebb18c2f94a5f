//! `stretchcap template from|layout`: marker templates for `label --template`.

use stretchcap_workflows::template::{
    MadeTemplate, TemplateFromSpec, TemplateLayoutSpec, template_from_layout, template_from_session,
};

use super::stdout::{JsonFlag, emit_json};

/// Where a template comes from.
#[derive(clap::Subcommand, Debug)]
pub enum TemplateCommand {
    /// From a labeled frame of an imported take (names from its tracks; the anchor: the
    /// take's most rigid well-shaped marker triple).
    From {
        #[command(flatten)]
        spec: TemplateFromSpec,
        #[command(flatten)]
        json: JsonFlag,
    },
    /// From a sensor layout's markers (`m0`, `m1`, ...; anchored at its frame markers).
    Layout {
        #[command(flatten)]
        spec: TemplateLayoutSpec,
        #[command(flatten)]
        json: JsonFlag,
    },
}

/// Runs `template`.
pub fn run(cmd: TemplateCommand) -> anyhow::Result<()> {
    let (made, json): (MadeTemplate, JsonFlag) = match cmd {
        TemplateCommand::From { spec, json } => (template_from_session(&spec)?, json),
        TemplateCommand::Layout { spec, json } => (template_from_layout(&spec)?, json),
    };
    if json.json {
        return emit_json(&made);
    }
    let frame = made.frame.map(|f| format!(" from frame {f}")).unwrap_or_default();
    println!("{}: {} markers{frame}, anchor {}", made.out.display(), made.markers, made.anchor.join(", "));
    Ok(())
}
