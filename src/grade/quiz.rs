//! Multiple-choice questions of exercises 2.1 and 2.2.
//!
//! Each question is emitted as a `question` event (printed as a prompt on a terminal) and the
//! answer is read as one line from the input: a letter (`b`), a 1-based number (`2`), or, for
//! programs, `{"answer": 1}` with a 0-based index. A right answer is followed by the
//! explanation; a wrong one by a nudge that does not give the answer away. End of input counts
//! as no answer.

use std::io::BufRead;

use super::events::{Event, Reporter};

/// One question.
pub struct Question {
    pub question: &'static str,
    pub choices: &'static [&'static str],
    /// Index of the right choice.
    pub answer: usize,
    /// Shown after a right answer.
    pub why: &'static str,
    /// Shown after a wrong answer.
    pub nudge: &'static str,
}

/// A choice from one line of input, if it names one of `n` choices.
pub fn parse_answer(line: &str, n: usize) -> Option<usize> {
    let t = line.trim();
    if t.starts_with('{') {
        let v: serde_json::Value = serde_json::from_str(t).ok()?;
        let i = v.get("answer")?.as_u64()? as usize;
        return (i < n).then_some(i);
    }
    let t = t.trim_end_matches([')', '.']).to_ascii_lowercase();
    if let Ok(k) = t.parse::<usize>() {
        return (1..=n).contains(&k).then(|| k - 1);
    }
    let mut chars = t.chars();
    match (chars.next(), chars.next()) {
        (Some(c), None) if c.is_ascii_lowercase() => {
            let i = (c as u8 - b'a') as usize;
            (i < n).then_some(i)
        }
        _ => None,
    }
}

/// Ask every question; returns how many were answered right. A line that names no choice is
/// asked again (up to three times); end of input stops the quiz.
pub fn ask(questions: &[Question], input: &mut dyn BufRead, r: &Reporter) -> usize {
    let mut right = 0;
    for (id, q) in questions.iter().enumerate() {
        let mut choice = None;
        let mut eof = false;
        for attempt in 0..3 {
            if attempt == 0 {
                r.emit(Event::Question {
                    id,
                    question: q.question.to_string(),
                    choices: q.choices.iter().map(|c| c.to_string()).collect(),
                });
            }
            let mut line = String::new();
            match input.read_line(&mut line) {
                Ok(0) | Err(_) => {
                    eof = true;
                    break;
                }
                Ok(_) => {}
            }
            choice = parse_answer(&line, q.choices.len());
            if choice.is_some() {
                break;
            }
            let last = (b'a' + q.choices.len().saturating_sub(1) as u8) as char;
            r.emit(Event::Answer {
                id,
                choice: None,
                correct: false,
                message: format!("please answer with a letter from a to {last}"),
            });
            if attempt < 2 {
                r.emit(Event::Question {
                    id,
                    question: q.question.to_string(),
                    choices: q.choices.iter().map(|c| c.to_string()).collect(),
                });
            }
        }
        match choice {
            Some(c) if c == q.answer => {
                right += 1;
                r.emit(Event::Answer {
                    id,
                    choice: Some(c),
                    correct: true,
                    message: q.why.to_string(),
                });
            }
            Some(c) => r.emit(Event::Answer {
                id,
                choice: Some(c),
                correct: false,
                message: q.nudge.to_string(),
            }),
            None => {
                let message = if eof {
                    "no answer (end of input)"
                } else {
                    "no answer"
                };
                r.emit(Event::Answer {
                    id,
                    choice: None,
                    correct: false,
                    message: message.to_string(),
                });
                if eof {
                    break;
                }
            }
        }
    }
    right
}

/// A lesson's quiz score: how many of its quizzes were answered right *the first time*.
/// `key` holds each quiz's right choice (`None` for a quiz that cannot be read, which never
/// counts), `first` the learner's first answer by quiz number. A wrong first answer shows the
/// explanation, so answering again cannot earn the point.
pub fn first_time_right(
    key: &[Option<usize>],
    first: Option<&std::collections::BTreeMap<usize, usize>>,
) -> usize {
    let Some(first) = first else {
        return 0;
    };
    key.iter()
        .enumerate()
        .filter(|(i, right)| right.is_some() && first.get(i) == right.as_ref())
        .count()
}

/// The questions with their answers and explanations (for `--use-soln` and `solution`).
pub fn answer_key(questions: &[Question]) -> String {
    let mut s = String::new();
    for (i, q) in questions.iter().enumerate() {
        let letter = (b'a' + q.answer as u8) as char;
        s.push_str(&format!(
            "{}. {}\n   Answer: {letter}) {}\n   {}\n\n",
            i + 1,
            q.question,
            q.choices[q.answer],
            q.why
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const QS: &[Question] = &[
        Question {
            question: "one?",
            choices: &["x", "y", "z"],
            answer: 1,
            why: "because",
            nudge: "look again",
        },
        Question {
            question: "two?",
            choices: &["p", "q"],
            answer: 0,
            why: "so",
            nudge: "hmm",
        },
    ];

    #[test]
    fn only_first_answers_that_were_right_count() {
        use std::collections::BTreeMap;
        let key = [Some(1), Some(0), None, Some(2)];
        assert_eq!(first_time_right(&key, None), 0);
        let first = BTreeMap::from([(0, 1), (1, 2), (2, 0), (3, 2)]);
        // Quiz 1 was first answered wrong; quiz 2 cannot be read.
        assert_eq!(first_time_right(&key, Some(&first)), 2);
        // An answer to a quiz the lesson no longer has is ignored.
        let stale = BTreeMap::from([(7, 1)]);
        assert_eq!(first_time_right(&key, Some(&stale)), 0);
    }

    #[test]
    fn answers_parse_as_letters_numbers_or_json() {
        assert_eq!(parse_answer("b\n", 3), Some(1));
        assert_eq!(parse_answer(" B) ", 3), Some(1));
        assert_eq!(parse_answer("3", 3), Some(2));
        assert_eq!(parse_answer("4", 3), None);
        assert_eq!(parse_answer(r#"{"answer": 0}"#, 3), Some(0));
        assert_eq!(parse_answer("d", 3), None);
        assert_eq!(parse_answer("maybe", 3), None);
    }

    #[test]
    fn right_and_wrong_answers_are_counted() {
        let (r, events) = Reporter::collecting();
        assert_eq!(ask(QS, &mut "b\na\n".as_bytes(), &r), 2);
        assert_eq!(ask(QS, &mut "a\na\n".as_bytes(), &r), 1);
        let ev = events.lock().unwrap();
        assert!(ev.iter().any(|e| matches!(e, Event::Answer { correct: false, message, .. } if message == "look again")));
    }

    #[test]
    fn junk_is_asked_again_and_end_of_input_stops() {
        let (r, events) = Reporter::collecting();
        assert_eq!(ask(QS, &mut "what\nb\n".as_bytes(), &r), 1);
        assert!(events.lock().unwrap().iter().any(|e| matches!(e, Event::Answer { choice: None, message, .. } if message.contains("from a to c"))));
        assert_eq!(ask(QS, &mut "".as_bytes(), &r), 0);
    }
}
