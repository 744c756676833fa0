//! A real browser: headless Chromium (Debian's `chromium` and `chromium-driver`, which
//! `.ci/run` installs when missing) driven over WebDriver. It opens the page, uploads a
//! bundled query through the page's own file input, waits for the results, checks the
//! ranking in the DOM against the library's own answer, and keeps a screenshot in
//! `target/tmp/serve-browser/` (Cargo's test temp folder). A broken mesh through the same
//! input must show the reader's message.
//!
//! Without the browser this test fails under CI (`CI` set) and otherwise says on stderr
//! that it did not run and how to install it.

mod common;

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use base64::Engine as _;
use common::*;
use heatseek_serve::client::request;
use serde_json::{json, Value};

const CHROMIUM: &str = "/usr/bin/chromium";
const DRIVER: &str = "/usr/bin/chromedriver";
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

struct Driver {
    child: Child,
    addr: SocketAddr,
    session: String,
}

impl Driver {
    fn start() -> Driver {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(DRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {DRIVER}: {e}"));
        let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
        let mut d = Driver {
            child,
            addr,
            session: String::new(),
        };
        assert!(
            eventually(20.0, || d
                .call("GET", "/status", None)
                .is_ok_and(|v| v["ready"] == true)),
            "chromedriver did not become ready"
        );
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {
                "binary": CHROMIUM,
                "args": ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                         "--window-size=1280,1000", "--enable-unsafe-swiftshader",
                         "--use-angle=swiftshader"]
            }
        }}});
        let v = d.call("POST", "/session", Some(caps)).expect("new session");
        d.session = v["sessionId"].as_str().expect("session id").to_string();
        d
    }

    /// One WebDriver command; the `value` of its answer, or the error's message.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Result<Value, String> {
        let body = body.map(|b| b.to_string()).unwrap_or_default();
        let r = request(
            self.addr,
            method,
            path,
            &[("Content-Type", "application/json")],
            body.as_bytes(),
        )
        .map_err(|e| e.to_string())?;
        let v: Value = r.json().map_err(|e| format!("{e}: {}", r.text()))?;
        if r.status != 200 {
            return Err(format!("{method} {path}: {} {}", r.status, v["value"]));
        }
        Ok(v["value"].clone())
    }

    fn cmd(&self, method: &str, path: &str, body: Value) -> Value {
        let p = format!("/session/{}{path}", self.session);
        self.call(method, &p, (!body.is_null()).then_some(body))
            .unwrap_or_else(|e| panic!("{e}"))
    }

    fn script(&self, js: &str) -> Value {
        self.cmd("POST", "/execute/sync", json!({"script": js, "args": []}))
    }

    fn wait_for(&self, secs: f64, js: &str) -> Value {
        let t0 = Instant::now();
        loop {
            let v = self.script(js);
            if !v.is_null() && v != false {
                return v;
            }
            assert!(
                t0.elapsed().as_secs_f64() < secs,
                "timed out waiting for: {js}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn upload(&self, file: &Path) {
        let el = self.cmd(
            "POST",
            "/element",
            json!({"using": "css selector", "value": "#file"}),
        );
        let id = el[ELEMENT].as_str().expect("element id").to_string();
        self.cmd(
            "POST",
            &format!("/element/{id}/value"),
            json!({"text": file.canonicalize().unwrap().to_str().unwrap()}),
        );
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = self.call("DELETE", &format!("/session/{}", self.session), None);
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn browser_present() -> bool {
    if Path::new(CHROMIUM).is_file() && Path::new(DRIVER).is_file() {
        return true;
    }
    let msg = format!(
        "the browser test needs {CHROMIUM} and {DRIVER} (Debian: apt-get install -y chromium chromium-driver; .ci/run installs them)"
    );
    assert!(
        std::env::var_os("CI").is_none(),
        "{msg}, and CI is set: it must run there"
    );
    eprintln!("NOT RUN: {msg}");
    false
}

#[test]
fn the_page_searches_with_a_real_browser() {
    if !browser_present() {
        return;
    }
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("serve-browser");
    std::fs::create_dir_all(&out).unwrap();
    let l = libs("serve-browser-libs");
    let s = serve(config(l, &l.a));
    let d = Driver::start();
    d.cmd(
        "POST",
        "/url",
        json!({"url": format!("http://{}/", s.addr)}),
    );
    d.wait_for(
        20.0,
        "return document.getElementById('library-summary').textContent.includes('12 shapes')",
    );

    let query = biped_query();
    d.upload(&query);
    let state = d.wait_for(
        120.0,
        "return document.getElementById('results').dataset.state || null",
    );
    let error = d.script("return document.getElementById('error').textContent");
    assert_eq!(state, "done", "the page shows an error: {error}");
    // Every thumbnail loaded.
    d.wait_for(
        30.0,
        "const imgs = [...document.querySelectorAll('#results img')]; \
         return imgs.length > 0 && imgs.every(i => i.complete && i.naturalWidth === 128)",
    );
    let dom = d.script(
        "return [...document.querySelectorAll('#results li button')].map(b => \
           [b.querySelector('.rank').textContent, b.dataset.cls, Number(b.dataset.shapeId)])",
    );
    let expected = heatseek_query::Searcher::open(&l.a)
        .unwrap()
        .search_file(&query, 10)
        .unwrap();
    let want: Vec<Value> = expected
        .hits
        .iter()
        .map(|h| json!([format!("#{}", h.rank), h.class, h.shape_id]))
        .collect();
    assert_eq!(dom, Value::Array(want), "the DOM ranking is the library's");
    assert_eq!(dom[0][1], "biped");
    let caption = d.wait_for(
        20.0,
        "const t = document.getElementById('viewer-caption').textContent; return t.startsWith('query:') ? t : null",
    );
    assert!(caption
        .as_str()
        .unwrap()
        .contains("biped-02--articulation-5.ply"));
    let shot = d.cmd("GET", "/screenshot", Value::Null);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot.as_str().unwrap())
        .unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    std::fs::write(out.join("results.png"), &png).unwrap();

    // Click the second hit: the viewer shows it.
    d.script("document.querySelectorAll('#results li button')[1].click(); return null");
    let cap = d.wait_for(
        20.0,
        "const t = document.getElementById('viewer-caption').textContent; return t.startsWith('query:') ? null : t",
    );
    assert!(
        cap.as_str().unwrap().contains(&expected.hits[1].path),
        "{cap}"
    );

    // A broken mesh through the same input: the reader's message on the page.
    let broken = out.join("broken.off");
    std::fs::write(&broken, "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n").unwrap();
    d.upload(&broken);
    let msg = d.wait_for(
        60.0,
        "const e = document.getElementById('error'); return e.hidden ? null : e.textContent",
    );
    assert!(
        msg.as_str()
            .unwrap()
            .contains("line 6: face index 7 out of range"),
        "{msg}"
    );
    let shot = d.cmd("GET", "/screenshot", Value::Null);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot.as_str().unwrap())
        .unwrap();
    std::fs::write(out.join("error.png"), &png).unwrap();
    eprintln!("screenshots in {}", out.display());
}
