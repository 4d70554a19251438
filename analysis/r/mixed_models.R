# Mixed-effects models of avlab answers, fitted with lme4.
#
# Usage: Rscript mixed_models.R [DATA.csv SPEC.csv OUT.json]
# (defaults: models_data.csv, models_spec.csv, mixed_models.json in the working directory;
# run by hand in a report folder it also writes mixed_models_rerun.csv, laid out as
# tables/mixed_models.csv, and prints it).
#
# DATA has one row per answer and model: model, y, participant, item and the factor columns.
# SPEC has one row per model: model, family ("binomial" or "gaussian"), formula (lme4 syntax).
# Every model is fitted by maximum likelihood (Laplace for binomial, REML = FALSE for
# gaussian) so that likelihood-ratio tests compare like with like. Fixed effects get Wald
# 95 % intervals (estimate +- 1.96 SE) and Wald p (normal reference, also for the t of a
# linear model). Each fixed term is tested by a likelihood-ratio test of type II: the model
# without the terms that contain it, against that model without the term itself.

suppressPackageStartupMessages(library(lme4))

args <- commandArgs(trailingOnly = TRUE)
by_hand <- length(args) == 0
if (by_hand) args <- c("models_data.csv", "models_spec.csv", "mixed_models.json")
data_all <- read.csv(args[1], stringsAsFactors = FALSE, colClasses = "character")
spec <- read.csv(args[2], stringsAsFactors = FALSE)

num <- function(x) {
  if (length(x) == 0 || is.null(x) || is.na(x) || !is.finite(x)) return("null")
  sprintf("%.17g", x)
}
str_json <- function(x) {
  x <- gsub("\\\\", "\\\\\\\\", x)
  x <- gsub("\"", "\\\\\"", x)
  x <- gsub("\n", " ", x)
  paste0("\"", x, "\"")
}

# The optimiser: bobyqa with room for 2e5 evaluations (lme4's FAQ for fits that stop at the
# default limit). `derivs`: lme4's finite-difference gradient and Hessian at the optimum,
# about 2 p^2 deviance evaluations for p parameters (648 for p = 18, by estimate over a third
# of a fit of 100,000 answers): computed for the reported models (their convergence check and standard
# errors are lme4's), not for the models of the likelihood-ratio tests, of which only the
# log-likelihood is read.
control_of <- function(family, derivs) {
  if (family == "binomial") {
    glmerControl(optimizer = "bobyqa", optCtrl = list(maxfun = 2e5), calc.derivs = derivs)
  } else {
    lmerControl(optimizer = "bobyqa", optCtrl = list(maxfun = 2e5), calc.derivs = derivs)
  }
}

# A warning of the optimiser or of lme4's convergence check; "boundary (singular) fit" is not
# one (a variance estimated at 0 is reported in `singular`).
convergence_trouble <- function(messages) {
  grepl("converge|gradient|Hessian|eigenvalue|maxfun|failure", messages, ignore.case = TRUE)
}

fit_once <- function(formula, family, d, derivs, start) {
  messages <- character(0)
  fit <- withCallingHandlers(
    if (family == "binomial") {
      glmer(formula, data = d, family = binomial, control = control_of(family, derivs),
            start = start)
    } else {
      lmer(formula, data = d, REML = FALSE, control = control_of(family, derivs),
           start = start)
    },
    warning = function(w) {
      messages <<- c(messages, conditionMessage(w))
      invokeRestart("muffleWarning")
    },
    message = function(m) {
      messages <<- c(messages, trimws(conditionMessage(m)))
      invokeRestart("muffleMessage")
    }
  )
  messages <- unique(c(messages, fit@optinfo$conv$lme4$messages))
  list(fit = fit, messages = messages,
       converged = fit@optinfo$conv$opt == 0 && !any(convergence_trouble(messages)))
}

# The starting values of a fit from another fit of the same data: its variance parameters and
# the estimates of the fixed effects both models have (lme4's FAQ: restart from the fit).
start_from <- function(formula, family, d, other) {
  if (is.null(other)) return(NULL)
  names <- colnames(model.matrix(nobars(formula), d))
  beta <- setNames(rep(0, length(names)), names)
  shared <- intersect(names, names(fixef(other)))
  beta[shared] <- fixef(other)[shared]
  if (family == "binomial") list(theta = getME(other, "theta"), fixef = beta)
  else list(theta = getME(other, "theta"))
}

# Fit once; a fit with a convergence warning is restarted once from its own estimates, and
# its convergence is then the restart's (the messages say so).
fit_one <- function(formula, family, d, derivs = TRUE, from = NULL) {
  one <- fit_once(formula, family, d, derivs, start_from(formula, family, d, from))
  if (!one$converged) {
    again <- fit_once(formula, family, d, derivs, start_from(formula, family, d, one$fit))
    again$messages <- c(paste("first fit:", one$messages),
                        "restarted from its own estimates", again$messages)
    one <- again
  }
  one
}

# Type II: term T is tested in the model without every term that contains T (other than T).
# Each distinct model is fitted once (the additive model serves both main effects and the
# interaction), without the derivatives.
lrt_of <- function(formula, family, d, full) {
  fixed <- attr(terms(nobars(formula)), "term.labels")
  parts <- strsplit(fixed, ":", fixed = TRUE)
  fits <- list()
  fitted <- function(f) {
    key <- paste(deparse(f), collapse = " ")
    if (is.null(fits[[key]])) {
      # From lme4's own start, not the full model's estimates: started there, bobyqa stopped
      # on the flat likelihood of the rank-deficient dominance model at optima that moved
      # the LRT's chi-square by 0.1 between runs of the same script.
      fits[[key]] <<- fit_one(f, family, d, derivs = FALSE)
      trouble <- fits[[key]]$messages[convergence_trouble(fits[[key]]$messages)]
      if (length(trouble)) notes <<- c(notes, paste0("LRT fit of ", key, ": ", trouble))
    }
    fits[[key]]
  }
  notes <- character(0)
  fits[[paste(deparse(formula), collapse = " ")]] <- full
  out <- list()
  for (i in seq_along(fixed)) {
    containing <- fixed[vapply(parts, function(p) all(parts[[i]] %in% p) &&
                                 length(p) > length(parts[[i]]), logical(1))]
    base_f <- formula
    for (t in containing) base_f <- update(base_f, as.formula(paste(". ~ . -", t)))
    reduced_f <- update(base_f, as.formula(paste(". ~ . -", fixed[i])))
    base <- fitted(base_f)
    reduced <- fitted(reduced_f)
    chisq <- as.numeric(2 * (logLik(base$fit) - logLik(reduced$fit)))
    df <- attr(logLik(base$fit), "df") - attr(logLik(reduced$fit), "df")
    out[[fixed[i]]] <- list(chisq = max(chisq, 0), df = df,
                            p = pchisq(max(chisq, 0), df, lower.tail = FALSE),
                            converged = base$converged && reduced$converged)
  }
  list(tests = out, notes = notes)
}

rows <- list()
add_row <- function(...) rows[[length(rows) + 1]] <<- list(...)
model_json <- character(0)
for (k in seq_len(nrow(spec))) {
  name <- spec$model[k]
  family <- spec$family[k]
  formula <- as.formula(spec$formula[k])
  d <- data_all[data_all$model == name, , drop = FALSE]
  d$y <- as.numeric(d$y)
  for (v in setdiff(all.vars(formula), "y")) d[[v]] <- factor(d[[v]], levels = unique(d[[v]]))
  one <- fit_one(formula, family, d)
  fit <- one$fit
  singular <- isSingular(fit)
  co <- summary(fit)$coefficients
  n_obs <- nrow(d)
  n_p <- length(unique(d$participant))
  n_i <- length(unique(d$item))
  common <- list(n_obs = n_obs, n_participants = n_p, n_items = n_i,
                 converged = one$converged, singular = singular)
  for (j in seq_len(nrow(co))) {
    est <- co[j, 1]
    se <- co[j, 2]
    stat <- co[j, 3]
    add_row(model = name, term = rownames(co)[j], estimate = est, se = se,
            ci_low = est - qnorm(0.975) * se, ci_high = est + qnorm(0.975) * se,
            z_or_t = stat, p = 2 * pnorm(-abs(stat)),
            lrt_chisq = NA, lrt_df = NA, lrt_p = NA, common = common)
  }
  vc <- as.data.frame(VarCorr(fit))
  for (j in seq_len(nrow(vc))) {
    grp <- vc$grp[j]
    add_row(model = name, term = if (grp == "Residual") "sd(residual)" else paste0("sd(", grp, ")"),
            estimate = vc$sdcor[j], se = NA, ci_low = NA, ci_high = NA, z_or_t = NA, p = NA,
            lrt_chisq = NA, lrt_df = NA, lrt_p = NA, common = common)
  }
  lrt <- lrt_of(formula, family, d, one)
  tests <- lrt$tests
  one$messages <- c(one$messages, lrt$notes)
  for (t in names(tests)) {
    add_row(model = name, term = paste0("LRT ", t), estimate = NA, se = NA, ci_low = NA,
            ci_high = NA, z_or_t = NA, p = NA, lrt_chisq = tests[[t]][["chisq"]],
            lrt_df = tests[[t]][["df"]], lrt_p = tests[[t]][["p"]],
            common = modifyList(common, list(converged = tests[[t]][["converged"]])))
  }
  model_json <- c(model_json, paste0(
    str_json(name), ": {\"messages\": [",
    paste(vapply(one$messages, str_json, ""), collapse = ", "), "], \"loglik\": ",
    num(as.numeric(logLik(fit))), "}"))
}

fields <- c("estimate", "se", "ci_low", "ci_high", "z_or_t", "p", "lrt_chisq", "lrt_df", "lrt_p")
row_json <- vapply(rows, function(r) {
  values <- vapply(fields, function(f) paste0(str_json(f), ": ", num(r[[f]])), "")
  c_ <- r$common
  paste0("{", str_json("model"), ": ", str_json(r$model), ", ", str_json("term"), ": ",
         str_json(r$term), ", ", paste(values, collapse = ", "),
         ", \"n_obs\": ", c_$n_obs, ", \"n_participants\": ", c_$n_participants,
         ", \"n_items\": ", c_$n_items, ", \"converged\": ", tolower(c_$converged),
         ", \"singular\": ", tolower(c_$singular), "}")
}, "")
writeLines(c(
  "{",
  paste0("\"lme4\": ", str_json(as.character(packageVersion("lme4"))), ","),
  paste0("\"R\": ", str_json(paste(R.version$major, R.version$minor, sep = ".")), ","),
  paste0("\"models\": {", paste(model_json, collapse = ", "), "},"),
  paste0("\"rows\": [", paste(row_json, collapse = ",\n"), "]"),
  "}"
), args[3])

if (by_hand) {
  table <- do.call(rbind, lapply(rows, function(r) {
    data.frame(model = r$model, term = r$term,
               estimate = r$estimate, se = r$se, ci_low = r$ci_low, ci_high = r$ci_high,
               z_or_t = r$z_or_t, p = r$p, lrt_chisq = r$lrt_chisq, lrt_df = r$lrt_df,
               lrt_p = r$lrt_p, n_obs = r$common$n_obs,
               n_participants = r$common$n_participants, n_items = r$common$n_items,
               converged = r$common$converged, singular = r$common$singular)
  }))
  write.csv(table, "mixed_models_rerun.csv", row.names = FALSE)
  print(table, digits = 4)
}
