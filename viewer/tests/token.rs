//! The viewer's server beyond loopback: refused without a token; with one, every request
//! needs it (a bearer header, or `?token=` once and then its cookie).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code

use std::sync::Arc;

use stretchcap_actors::Meters;
use stretchcap_viewer::{Scene, ViewerError, ViewerServer};

fn scene() -> Scene {
    Scene {
        name: "t".into(),
        mode: "live".into(),
        rest: vec![0.0; 9],
        flat: vec![0.0; 6],
        triangles: vec![0, 1, 2],
        triangle_cell: vec![0],
        cells: 1,
        markers: vec![0],
        timeline: None,
    }
}

/// A page, a script and a three.js module file where the server looks for them.
fn assets() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("index.html"), "<!doctype html><title>viewer</title>").unwrap();
    std::fs::write(dir.path().join("app.js"), "// the page's script").unwrap();
    let three = dir.path().join("node_modules/three/build");
    std::fs::create_dir_all(&three).unwrap();
    std::fs::write(three.join("three.module.js"), "export {};").unwrap();
    dir
}

fn status(req: ureq::RequestBuilder<ureq::typestate::WithoutBody>) -> (u16, Option<String>) {
    let r = req.call().unwrap();
    let cookie = r.headers().get("set-cookie").map(|v| v.to_str().unwrap().to_string());
    (r.status().as_u16(), cookie)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn beyond_loopback_the_viewer_needs_the_token() {
    let dir = assets();
    let (frames, _) = tokio::sync::broadcast::channel(4);
    let refused = ViewerServer::start(
        "0.0.0.0:0".parse().unwrap(),
        dir.path(),
        scene(),
        frames.clone(),
        Meters::default(),
        None,
        None,
    )
    .await;
    assert!(matches!(refused, Err(ViewerError::Unprotected(_))), "{:?}", refused.err());
    let token: Arc<str> = Arc::from("t0ken-for-the-viewer");
    let meters = Meters::default();
    let server = ViewerServer::start(
        "0.0.0.0:0".parse().unwrap(),
        dir.path(),
        scene(),
        frames,
        meters.clone(),
        Some(token.clone()),
        None,
    )
    .await
    .unwrap();
    let base = format!("http://127.0.0.1:{}", server.addr().port());
    let checks = tokio::task::spawn_blocking(move || {
        let agent: ureq::Agent = ureq::Agent::config_builder().http_status_as_error(false).build().into();
        let no_token = status(agent.get(format!("{base}/")));
        let wrong = status(agent.get(format!("{base}/?token=t0ken-for-the-vieweR")));
        let right = status(agent.get(format!("{base}/?token={token}")));
        let cookie = agent
            .get(format!("{base}/api/scene"))
            .header("Cookie", format!("stretchcap_token={token}"))
            .call()
            .unwrap()
            .body_mut()
            .read_to_string()
            .unwrap();
        let bearer = status(agent.get(format!("{base}/app.js")).header("Authorization", format!("Bearer {token}")));
        let scene_without = status(agent.get(format!("{base}/api/scene")));
        (no_token, wrong, right, cookie, bearer, scene_without)
    })
    .await
    .unwrap();
    let (no_token, wrong, right, cookie, bearer, scene_without) = checks;
    assert_eq!(no_token.0, 401);
    assert_eq!(wrong.0, 401);
    assert_eq!(right.0, 200);
    let set = right.1.expect("no cookie set");
    assert!(
        set.starts_with("stretchcap_token=") && set.contains("HttpOnly") && set.contains("SameSite=Strict"),
        "{set}"
    );
    assert!(cookie.contains("\"name\":\"t\""), "{cookie}");
    assert_eq!(bearer.0, 200);
    assert_eq!(scene_without.0, 401);
    assert_eq!(meters.get("viewer.unauthorized"), Some(3.0));
    server.stop();
}
