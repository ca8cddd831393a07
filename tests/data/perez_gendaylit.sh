#!/usr/bin/env bash
# Regenerates perez_gendaylit.csv: Radiance's gendaylit (NREL/Radiance, src/gen/gendaylit.c,
# version 2.6 with the dew-point efficacy; built with
#   gcc -O1 -Isrc/common -Isrc/gen -o gendaylit src/gen/gendaylit.c src/gen/sun.c \
#       src/common/color.c src/common/spec_rgb.c src/common/fixargv0.c -lm)
# run on each case with -O 1 (solar radiance) and -O 2 (luminance): their ratios are the direct
# and diffuse luminous efficacies whatever gendaylit's own 145-point normalisation, and its
# brightfunc arguments 3..7 are the Perez coefficients a..e. With -ang gendaylit takes day
# number 0 for the eccentricity (1.03420; day 1: 1.03423).
set -euo pipefail
GENDAYLIT=${GENDAYLIT:-gendaylit}
echo "altitude_deg,direct_normal,diffuse_horizontal,dew_point,epsilon,delta,water,a,b,c,d,e,direct_efficacy,diffuse_efficacy"
while read -r alt dn dh td; do
  [ -z "$alt" ] && continue
  o1=$("$GENDAYLIT" -ang "$alt" 0 -W "$dn" "$dh" -d "$td" -O 1 2>/dev/null)
  o2=$("$GENDAYLIT" -ang "$alt" 0 -W "$dn" "$dh" -d "$td" -O 2 2>/dev/null)
  paste <(echo "$o1" | awk '/^# epsilon/{e=$(NF-2);d=$(NF-1);w=$NF} /^3 /{s=$2} /^10 /{n=$2;a=$4;b=$5;c=$6;dd=$7;ee=$8} END{print e,d,w,a,b,c,dd,ee,s,n}') \
        <(echo "$o2" | awk '/^3 /{s=$2} /^10 /{n=$2} END{print s,n}') |
  awk -v alt="$alt" -v dn="$dn" -v dh="$dh" -v td="$td" '{
    de = ($9 > 0) ? $11/$9 : 0; fe = ($10 > 0) ? $12/$10 : 0;
    printf "%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%.5g,%.5g\n", alt,dn,dh,td,$1,$2,$3,$4,$5,$6,$7,$8,de,fe }'
done <<'CASES'
40 0 100 11
40 0 300 5
60 0 450 15
10 0 80 0
5 0 30 -5
30 50 250 12
30 120 200 8
50 200 180 10
70 300 150 18
20 150 100 3
45 400 120 11
60 500 110 14
75 600 100 20
15 450 90 -2
80 850 80 16
65 750 95 11
50 700 60 7
35 650 70 9
25 600 80 4
12 400 60 1
8 250 45 -3
3 100 25 0
2 60 20 -8
55 900 40 11
45 950 30 13
86 800 120 22
30 20 400 15
60 10 500 18
40 1000 15 5
20 300 250 10
CASES
