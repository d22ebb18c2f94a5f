//! `stretchcap ctl [--server URL] start|stop|list|status|annotate`: the command-line client
//! of `stretchcap serve`'s control API. The token comes from `--token` or
//! `STRETCHCAP_TOKEN`. Exit codes (README): 3 for an unknown session, 4 for a refusal,
//! 5 when the service cannot be reached, 6 from `status` when it is degraded.

use std::time::Duration;

use anyhow::{Context, bail};
use serde_json::Value;

use crate::exit::{Exit, coded};

/// Arguments of `ctl`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The service's address.
    #[arg(long, default_value = "http://127.0.0.1:7878", global = true)]
    server: String,
    /// The bearer token (default: the environment variable STRETCHCAP_TOKEN).
    #[arg(long, env = "STRETCHCAP_TOKEN", hide_env_values = true, global = true)]
    token: Option<String>,
    #[command(subcommand)]
    command: CtlCommand,
}

/// What a session is annotated with.
#[derive(clap::Args, Debug)]
pub struct NoteArgs {
    /// Who wears the sensor.
    #[arg(long)]
    subject: Option<String>,
    /// A photo of the sensor's placement.
    #[arg(long)]
    photo: Option<String>,
    /// Free notes.
    #[arg(long)]
    notes: Option<String>,
}

/// What to ask the service.
#[derive(clap::Subcommand, Debug)]
pub enum CtlCommand {
    /// Start recording a session; prints its id.
    Start {
        /// Session name (default: the config's `[session] name`).
        #[arg(long)]
        name: Option<String>,
        #[command(flatten)]
        notes: NoteArgs,
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
    /// Stop the session being recorded (or check that it is ID); prints its rows.
    Stop {
        /// The session expected to be recording.
        id: Option<String>,
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
    /// "Hold still": re-zero the live reconstruction of the session being recorded from its
    /// next rounds (the user at rest); prints the gains' range when it is done.
    Rezero {
        /// The session expected to be recording.
        id: Option<String>,
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
    /// Annotate a session (`current`: the one being recorded).
    Annotate {
        /// The session.
        id: String,
        #[command(flatten)]
        notes: NoteArgs,
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
    /// The sessions: id, state and rows.
    List {
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
    /// The service's health (stages, sources, sync offsets, disk).
    Status {
        /// Print the JSON the API returns.
        #[arg(long)]
        json: bool,
    },
}

struct Client {
    agent: ureq::Agent,
    server: String,
    token: Option<String>,
}

impl Client {
    /// The reply to `method path` if it is a success (2xx); otherwise an error whose exit
    /// code says why (`crate::exit`).
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> anyhow::Result<Value> {
        let (status, value) = self.send(method, path, body)?;
        if !status.is_success() {
            return Err(refused(method, path, status, &value));
        }
        Ok(value)
    }

    /// The status and JSON body of `method path`, whatever the status; a service that
    /// cannot be reached is an `Unreachable` error.
    fn send(&self, method: &str, path: &str, body: Option<Value>) -> anyhow::Result<(ureq::http::StatusCode, Value)> {
        let url = format!("{}{path}", self.server.trim_end_matches('/'));
        let auth = self.token.as_ref().map(|t| format!("Bearer {t}"));
        let result = match method {
            "GET" => {
                let r = self.agent.get(&url);
                match &auth {
                    Some(a) => r.header("Authorization", a).call(),
                    None => r.call(),
                }
            }
            "PATCH" | "POST" => {
                let r = if method == "POST" { self.agent.post(&url) } else { self.agent.patch(&url) };
                let r = match &auth {
                    Some(a) => r.header("Authorization", a),
                    None => r,
                };
                match body {
                    Some(b) => r.send_json(b),
                    None => r.send_empty(),
                }
            }
            other => bail!("unsupported method {other}"),
        };
        let mut resp = result.map_err(|e| {
            coded(Exit::Unreachable, format!("{method} {url}: {e}: is `stretchcap serve` running there?"))
        })?;
        let status = resp.status();
        let text = resp.body_mut().read_to_string().with_context(|| format!("{method} {url}: reading the reply"))?;
        let value: Value = serde_json::from_str(&text).unwrap_or(Value::String(text));
        Ok((status, value))
    }
}

/// The error for a reply that is not a success, with the exit code its status means.
fn refused(method: &str, path: &str, status: ureq::http::StatusCode, reply: &Value) -> anyhow::Error {
    let msg = reply["error"].as_str().map_or_else(|| reply.to_string(), str::to_string);
    let exit = match status.as_u16() {
        404 => Exit::NotFound,
        400..=499 | 507 => Exit::Refused,
        _ => Exit::Failed,
    };
    coded(exit, format!("{method} {path}: {status}: {msg}"))
}

fn annotations(n: NoteArgs) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    for (k, v) in [("subject", n.subject), ("placement_photo", n.photo), ("notes", n.notes)] {
        if let Some(v) = v {
            m.insert(k.into(), Value::String(v));
        }
    }
    m
}

fn rows_total(session: &Value) -> u64 {
    session["rows"].as_object().map_or(0, |r| r.values().filter_map(Value::as_u64).sum())
}

/// `writeln!` into the output string (writing to a `String` cannot fail).
macro_rules! outln {
    ($out:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($out, $($arg)*);
    }};
}

/// Runs `ctl`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config =
        ureq::Agent::config_builder().http_status_as_error(false).timeout_global(Some(Duration::from_secs(60))).build();
    let client = Client { agent: config.into(), server: args.server, token: args.token };
    let mut out = String::new();
    match args.command {
        CtlCommand::Start { name, notes, json } => {
            let mut body = annotations(notes);
            if let Some(n) = name {
                body.insert("name".into(), Value::String(n));
            }
            let s = client.call("POST", "/sessions", Some(Value::Object(body)))?;
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&s)?);
            } else {
                outln!(out, "{}", s["id"].as_str().unwrap_or_default());
            }
        }
        CtlCommand::Stop { id, json } => {
            let path = format!("/sessions/{}/stop", id.as_deref().unwrap_or("current"));
            let s = client.call("POST", &path, None)?;
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&s)?);
            } else {
                outln!(
                    out,
                    "{}\t{}\t{} rows",
                    s["id"].as_str().unwrap_or_default(),
                    s["state"].as_str().unwrap_or_default(),
                    rows_total(&s)
                );
            }
        }
        CtlCommand::Rezero { id, json } => {
            let path = format!("/sessions/{}/rezero", id.as_deref().unwrap_or("current"));
            let s = client.call("POST", &path, None)?;
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&s)?);
            } else {
                outln!(
                    out,
                    "re-zeroed at round {} from {} rounds: gains {:.4} to {:.4}",
                    s["round_seq"],
                    s["rounds"],
                    s["gain_min"].as_f64().unwrap_or(f64::NAN),
                    s["gain_max"].as_f64().unwrap_or(f64::NAN)
                );
            }
        }
        CtlCommand::Annotate { id, notes, json } => {
            let body = annotations(notes);
            if body.is_empty() {
                bail!("annotate: give --subject, --photo or --notes");
            }
            let s = client.call("PATCH", &format!("/sessions/{id}/annotations"), Some(Value::Object(body)))?;
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&s)?);
            }
        }
        CtlCommand::List { json } => {
            let list = list_all(&client)?;
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&list)?);
            } else {
                for s in list.as_array().into_iter().flatten() {
                    outln!(
                        out,
                        "{}\t{}\t{} rows",
                        s["id"].as_str().unwrap_or_default(),
                        s["state"].as_str().unwrap_or_default(),
                        rows_total(s)
                    );
                }
            }
        }
        CtlCommand::Status { json } => {
            // 503 is the service saying it is degraded: print the document, then exit 6.
            let (code, h) = client.send("GET", "/health", None)?;
            if code != 200 && code != 503 {
                return Err(refused("GET", "/health", code, &h));
            }
            if json {
                outln!(out, "{}", serde_json::to_string_pretty(&h)?);
            } else {
                let age = |src: &str| {
                    h["sources"][src]["last_data_age_s"].as_f64().map_or("never".into(), |a| format!("{a:.1} s ago"))
                };
                outln!(out, "status     {}", h["status"].as_str().unwrap_or_default());
                outln!(out, "recording  {}", h["recording"].as_str().unwrap_or("-"));
                if let Some(r) = h["refusing_sessions"].as_str() {
                    outln!(out, "refusing   {r}");
                }
                outln!(out, "board      data {}", age("board"));
                if h["sources"]["mocap"]["configured"].as_bool() == Some(true) {
                    outln!(out, "mocap      data {}", age("mocap"));
                }
                let off = |src: &str| h["sync_offset_ms"][src].as_f64().map_or("-".into(), |o| format!("{o:.3} ms"));
                outln!(out, "offsets    board {} mocap {}", off("board"), off("mocap"));
            }
            if h["status"] != "ok" {
                print_quietly(&out)?;
                return Err(coded(Exit::Degraded, "the service is degraded (see above)"));
            }
        }
    }
    print_quietly(&out)
}

/// Writes `out` to standard output; a reader that went away (`ctl list | head`) is not an
/// error, as with other Unix tools.
fn print_quietly(out: &str) -> anyhow::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}

/// Sessions the client asks for per `GET /sessions` page.
const PAGE: usize = 1000;

/// Every session, page after page (`?limit=&after=`).
fn list_all(client: &Client) -> anyhow::Result<Value> {
    let mut all = Vec::new();
    let mut after: Option<String> = None;
    loop {
        let path = match &after {
            Some(a) => format!("/sessions?limit={PAGE}&after={}", query_escape(a)),
            None => format!("/sessions?limit={PAGE}"),
        };
        let page = client.call("GET", &path, None)?;
        let page = page.as_array().cloned().unwrap_or_default();
        let full = page.len() == PAGE;
        after = page.last().and_then(|s| s["id"].as_str()).map(str::to_string);
        all.extend(page);
        if !full || after.is_none() {
            return Ok(Value::Array(all));
        }
    }
}

/// `s` percent-encoded for a query value (only unreserved characters stay).
fn query_escape(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}
