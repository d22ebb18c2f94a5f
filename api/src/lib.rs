//! The control API's request bodies and the one parser every handler uses: `POST /sessions`
//! takes a [`StartRequest`], `PATCH /sessions/{id}/annotations` an [`Annotations`]. No HTTP
//! here (the service maps [`BodyError`] to its status codes), so the fuzzer's `api_body`
//! target builds without the service.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// `POST /sessions`: start recording.
#[derive(Debug, Default, Clone, Deserialize, Serialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct StartRequest {
    /// Name of the session (default, or null: `[session] name`); its id is
    /// `NAME-UNIXSECONDS`.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(pattern = "^[A-Za-z0-9._-]{1,100}$"))]
    pub name: Option<String>,
    /// Who wears the sensor.
    #[serde(default)]
    pub subject: Option<String>,
    /// A photo of the sensor's placement (a path on the capture PC).
    #[serde(default)]
    pub placement_photo: Option<String>,
    /// Free notes.
    #[serde(default)]
    pub notes: Option<String>,
}

/// What an experimenter notes about a session.
#[derive(Debug, Default, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Annotations {
    /// Who wears the sensor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subject: Option<String>,
    /// A photo of the sensor's placement (a path on the capture PC).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub placement_photo: Option<String>,
    /// Free notes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
}

impl Annotations {
    /// Replaces every field `update` gives.
    pub fn merge(&mut self, update: Annotations) {
        if update.subject.is_some() {
            self.subject = update.subject;
        }
        if update.placement_photo.is_some() {
            self.placement_photo = update.placement_photo;
        }
        if update.notes.is_some() {
            self.notes = update.notes;
        }
    }
}

/// Why a request body was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BodyError {
    /// Not JSON by its content type.
    #[error("the body must be application/json")]
    NotJson,
    /// JSON that does not fit, with where.
    #[error("the JSON body{at}: {detail}")]
    Invalid {
        /// ` at PATH`, or empty at the top level.
        at: String,
        /// What serde said.
        detail: String,
    },
}

/// Parses a JSON body of content type `content_type` (absent: taken as JSON); an empty or
/// all-whitespace body is `T::default()`. The error names the field.
pub fn parse_body<T: DeserializeOwned + Default>(content_type: Option<&str>, bytes: &[u8]) -> Result<T, BodyError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Ok(T::default());
    }
    let json = content_type
        .is_none_or(|v| v.split(';').next().is_some_and(|m| m.trim().eq_ignore_ascii_case("application/json")));
    if !json {
        return Err(BodyError::NotJson);
    }
    // An object, as the document says: serde would also take a struct from an array of its
    // fields in order (`[null, null]`; schemathesis found it accepted).
    if bytes.iter().find(|b| !b.is_ascii_whitespace()) != Some(&b'{') {
        return Err(BodyError::Invalid { at: String::new(), detail: "expected a JSON object".into() });
    }
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    let value = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let path = e.path().to_string();
        let at = if path == "." { String::new() } else { format!(" at {path}") };
        BodyError::Invalid { at, detail: e.into_inner().to_string() }
    })?;
    // Nothing but whitespace after the object.
    de.end().map_err(|e| BodyError::Invalid { at: String::new(), detail: e.to_string() })?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn bodies_parse_and_errors_name_the_field() {
        let r: StartRequest = parse_body(Some("application/json; charset=utf-8"), br#"{"subject":"P1"}"#).unwrap();
        assert_eq!(r.subject.as_deref(), Some("P1"));
        let r: StartRequest = parse_body(None, b"  \n").unwrap();
        assert!(r.name.is_none());
        assert_eq!(parse_body::<StartRequest>(Some("text/plain"), b"{}").unwrap_err(), BodyError::NotJson);
        let e = parse_body::<Annotations>(None, br#"{"notes": 3}"#).unwrap_err().to_string();
        assert!(e.contains("at notes") && e.contains("invalid type"), "{e}");
        let e = parse_body::<Annotations>(None, br#"{"colour": "red"}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `colour`"), "{e}");
        // Only an object, and nothing after it.
        let e = parse_body::<StartRequest>(None, b"[null, null]").unwrap_err().to_string();
        assert!(e.contains("expected a JSON object"), "{e}");
        let e = parse_body::<StartRequest>(None, br#"{} {"name": "x"}"#).unwrap_err().to_string();
        assert!(e.contains("trailing"), "{e}");
    }
}
