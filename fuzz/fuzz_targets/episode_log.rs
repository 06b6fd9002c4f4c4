//! Fuzz target `episode_log`: arbitrary UTF-8 as an episode log (`rtqmdp replay LOG`), read by
//! `EpisodeLog::parse` and, when it reads, rendered by `replay::html`. Reading may refuse but
//! must not panic; a log that reads must render, and the page's embedded JSON must hold no
//! `<`, `>` or `&` (so no text of the log can end the script element or open an HTML comment
//! in it) and parse back to the same log.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rtqmdp_experiments::episode::EpisodeLog;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(log) = EpisodeLog::parse(text, "fuzz.json") else {
        return;
    };
    let page = rtqmdp_experiments::replay::html(&log).expect("a log that reads renders");
    let start = page.find("id=\"log\">").expect("the log element") + 9;
    let end = start + page[start..].find("</script>").expect("its end");
    let json = &page[start..end];
    assert!(!json.contains(['<', '>', '&']));
    let back: EpisodeLog = serde_json::from_str(json).expect("the embedded JSON parses");
    assert_eq!(back, log);
});
