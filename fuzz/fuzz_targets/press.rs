//! The console's request body for a button press: any bytes give a press or a `BodyError`
//! (which the console turns into 400, 404 or 413), and a press names a task of the job.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tandem_agents::human::buttons::{Press, PressKind, parse_press};

fuzz_target!(|data: &[u8]| {
    let ids: Vec<String> = (0..9).map(|i| format!("t{i:02}")).collect();
    for kind in [PressKind::Answer, PressKind::Done] {
        if let Ok(press) = parse_press(kind, data, &ids) {
            let task = match press {
                Press::Answer { task, .. } | Press::Done { task } => task,
            };
            assert!(task < ids.len());
        }
    }
});
